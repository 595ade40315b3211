"""The object-oriented model of r cooperating arms (paper §2–3; docs/model.md), in CasADi.

Structure, so that cost grows linearly with r:

* per arm **type** (one arm description with one base-frame gravity) SX Functions are built
  once and called by every arm of that type with its own base pose and grasp as inputs: for
  the matrix Functions (H, L, J⁺, ...) the kernels of ``KERNELS`` (hand and stick-tip
  kinematics in Σ0, D_i, E_i, each Function calling the smallest that has what it reads) and
  ``inverse`` (P_i = J_i⁺ D_biᵀ; ``inverse_null`` with the null-space projector I − J_i⁺ J_i),
  and the control step's ``step_measure`` / ``step_torque`` (see ``ArmType._step_kernels``),
  which the damped L calls too;
* the system Functions are MX graphs that call those per-arm Functions and couple the arms only
  through U, applied block by block: s_a is the mean of the tip twists, s_r their differences from
  it, f_a the sum of the tip wrenches, f_r their differences from the last one.

The block forms used (derived from the definitions in docs/model.md#system-dynamics-6; P_i = J_i⁺
D_biᵀ, J_bi = D_bi⁻ᵀ J_i):
  J       row a: J_bi / r;           row r_j: J_bi (δ_ij − 1/r)
  J⁺      row i: [P_i, P_i (δ_ij − δ_ir)]                      (J⁺ = J_h⁺ D_hᵀ U⁻ᵀ)
  H       row i: [D_i P_i + J_biᵀ M_a / r, D_i P_i (δ_ij − δ_ir)]
  L       row i: E_i − D_i P_i b_i + D_i (I − J_i⁺ J_i) σ_i + J_biᵀ N_a / r
with b_i the tip acceleration bias, since J⁺ J̇θ̇ = J_h⁺ D_hᵀ b and J⁺ J = blockdiag(J_i⁺ J_i).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..description.system import PAYLOAD_LAYOUT, PAYLOAD_SIZE, SystemDescription
from .forward_dynamics import ChainDynamics, closed_chain_dynamics
from .rotation import exp_so3, log_so3, skew
from .symbolic_arm import BIAS_ROWS, ArmModelOptions, SymbolicArm, wrist_centre

GEOMETRY_SIZE = 24
"""Per-arm geometry input: vec(R_base) (9, column-major), p_base (3), l_hand (3), vec(R_grasp)
(9)."""

STEP_TORQUES = ("tau_pm", "tau_f")
"""The outputs of ``control`` / ``control_dls`` (and per arm of ``step_torque``): τ_pm = τ_p +
τ_m = H x_p + L (one inverse dynamics per arm at the commanded joint acceleration) and
τ_f = Jᵀ J_e x_f."""

OBJECT_TERMS = 15
"""The object's part of the step terms: vec(R_a) (9), ω_a (3), l_e (3). They do not depend on
the payload: ``control`` forms M_a and N_a from them and its own ``payload`` input."""

NPAYLOAD = PAYLOAD_SIZE
"""Size of the ``payload`` input: [m, c_x, c_y, c_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]
(``generator.description.system.PAYLOAD_LAYOUT``)."""


KERNELS = {
    "pose": ("position", ("p_b", "R_b")),
    "orientation": ("position", ("R_b", "l")),
    "jacobian": ("position", ("J_b",)),
    "hand_jacobian": ("position", ("l", "J_h")),
    "kinematics": ("position", ("R_b", "l", "J_h", "J_b", "D")),
    "motion": ("motion", ("R_h", "R_b", "l", "s_b")),
    "tip_bias": ("motion", ("b",)),
    "terms": ("motion", ("R_b", "l", "J_h", "J_b", "b", "D", "E")),
    "hand_terms": ("motion", ("p_h", "J_h", "Jdot_qdot_h", "D", "E")),
}
"""The per-arm kernels of the system Functions (``ArmType``): name -> (inputs, outputs). Each
system Function calls the smallest one that has what it reads, since a call runs its kernel
whole (``operations.executed_operation_count``): ``pose`` (z), ``orientation`` (D_h, D_e,
J_e, M_a), ``jacobian`` (J), ``hand_jacobian`` (J⁺, the damped J⁺), ``kinematics`` (H),
``motion`` (u, N_a, sensor), ``tip_bias`` (J̇θ̇), ``terms`` (L), ``hand_terms``
(arm_terms); the damped L calls the step's kernels (``SymbolicSystem._l_dls``). "position"
kernels take (q, geometry), "motion" ones (q, qd, geometry)."""


@dataclass(frozen=True)
class SystemModelOptions:
    """What the multi-arm model includes (applied to every arm)."""

    rotors: bool = True
    """Rotor inertia on the diagonal of each D_i."""
    friction: str = "none"
    """Joint friction in each E_i: "none", "exact" or "smooth" (see ArmModelOptions)."""
    smooth_width: float = 0.01
    """Width of the smooth Coulomb model, rad/s."""

    def arm_options(self, gravity) -> ArmModelOptions:
        return ArmModelOptions(
            gravity=tuple(float(g) for g in gravity),
            rotors=self.rotors,
            friction=self.friction,
            smooth_width=self.smooth_width,
        )


def geometry_vector(base: np.ndarray, grasp: np.ndarray) -> np.ndarray:
    """The per-arm geometry input of ``ArmType.terms`` (see GEOMETRY_SIZE)."""
    return np.concatenate(
        [
            base[:3, :3].flatten(order="F"),
            base[:3, 3],
            grasp[:3, 3],
            grasp[:3, :3].flatten(order="F"),
        ]
    )


def _stick_matrix(l):
    """D(l) = [[I3, 0], [−[l]×, I3]] (docs/model.md#stick-maps: f_bi = D_bi f_hi)."""
    z = ca.DM.zeros(3, 3)
    return ca.vertcat(ca.horzcat(ca.DM.eye(3), z), ca.horzcat(-skew(l), ca.DM.eye(3)))


def inertia_matrix(v):
    """The symmetric 3 x 3 inertia of [I_xx, I_yy, I_zz, I_xy, I_xz, I_yz] (CasADi)."""
    return ca.vertcat(
        ca.horzcat(v[0], v[3], v[4]), ca.horzcat(v[3], v[1], v[5]), ca.horzcat(v[4], v[5], v[2])
    )


def object_inertia(r_a, payload):
    """M_a at O_a, world axes, for an object whose centre of mass is c (Σa) from O_a
    (docs/model.md#object-dynamics): with ρ = R_a c and I_c = R_a I_body R_aᵀ,
    M_a = [[m I3, −m [ρ]×], [m [ρ]×, I_c − m [ρ]×²]]. Returns (M_a, ρ)."""
    m = payload[0]
    rho = ca.mtimes(r_a, payload[1:4])
    i_c = ca.mtimes(ca.mtimes(r_a, inertia_matrix(payload[4:10])), r_a.T)
    s = skew(rho)
    i_o = i_c - m * ca.mtimes(s, s)  # parallel axes: inertia about O_a
    m_a = ca.vertcat(ca.horzcat(m * ca.DM.eye(3), -m * s), ca.horzcat(m * s, i_o))
    return m_a, rho


def object_bias(m_a, rho, w_a, payload, gravity):
    """N_a = [m ω × (ω × ρ) − m g; ω × (I_O ω) − m ρ × g] (I_O the lower right block of M_a;
    docs/model.md#object-dynamics)."""
    m = payload[0]
    g = ca.DM(gravity)
    return ca.vertcat(
        m * ca.cross(w_a, ca.cross(w_a, rho)) - m * g,
        ca.cross(w_a, ca.mtimes(m_a[3:, 3:], w_a)) - m * ca.cross(rho, g),
    )


class PayloadFunction(ca.Function):
    """A CasADi Function whose last input is ``payload``, called without it: the description's
    payload (``payload_default``) is appended. With every input given it is the plain Function
    (the same graph; code generation sees a ca.Function)."""

    def __init__(self, f: ca.Function, default: np.ndarray):
        super().__init__(f)
        if f.name_in()[-1] != "payload":
            raise ValueError(f"{f.name()}: the last input is not payload")
        self.payload_default = np.asarray(default, dtype=float)

    def __call__(self, *args, **kwargs):
        if not kwargs and len(args) == self.n_in() - 1:
            args = args + (self.payload_default,)
        return super().__call__(*args, **kwargs)


def _manipulability(j):
    """Yoshikawa's w = sqrt(det(J Jᵀ)) of a 6 x n Jacobian, by a Cholesky factorisation of
    J Jᵀ (det = Π L_kk²); clamped at zero so a singular J gives 0, never NaN."""
    a = ca.mtimes(j, j.T)
    n = a.shape[0]
    low = [[None] * n for _ in range(n)]
    w = 1
    for k in range(n):
        d = ca.fmax(a[k, k] - sum((low[k][m] ** 2 for m in range(k)), 0), 0)
        low[k][k] = ca.sqrt(d)
        w = w * low[k][k]
        for i in range(k + 1, n):
            acc = a[i, k] - sum((low[i][m] * low[k][m] for m in range(k)), 0)
            low[i][k] = ca.if_else(low[k][k] > 0, acc / ca.fmax(low[k][k], 1e-300), 0)
    return w


class ArmType:
    """The per-arm Functions shared by every arm of one type (description + base gravity)."""

    def __init__(self, arm_model: SymbolicArm, name: str):
        """Long because it builds the arm type's per-use kernels from one set of symbols (geometry,
        θ, θ̇ and their slices); split, each piece would have to re-create or pass the same
        symbols."""
        self.model, self.name = arm_model, name
        n = arm_model.arm.n
        self.n = n
        q, qd = arm_model.q, arm_model.qd
        ex = arm_model.expressions
        geom = ca.SX.sym("geometry", GEOMETRY_SIZE)
        rb = ca.reshape(geom[0:9], 3, 3)
        pb = geom[9:12]
        l_hand = geom[12:15]
        rg = ca.reshape(geom[15:24], 3, 3)
        t = ex["T"]
        r_h = ca.mtimes(rb, t[:3, :3])
        p_h = ca.mtimes(rb, t[:3, 3]) + pb
        jv, jw = ca.mtimes(rb, ex["J"][:3, :]), ca.mtimes(rb, ex["J"][3:, :])
        jdv, jdw = ca.mtimes(rb, ex["Jdot_qdot"][:3]), ca.mtimes(rb, ex["Jdot_qdot"][3:])
        l = ca.mtimes(r_h, l_hand)  # virtual stick O_hi -> O_a, world axes
        p_b = p_h + l
        r_b = ca.mtimes(r_h, rg)  # object orientation seen through this arm
        j_b = ca.vertcat(jv - ca.mtimes(skew(l), jw), jw)  # D_bi^-T J_i
        w = ca.mtimes(jw, qd)
        # Tip bias: the stick rotates with the hand (docs/model.md#multi-arm-jacobian: J̇ includes
        # d/dt D_h^-T).
        b = ca.vertcat(jdv + ca.cross(jdw, l) + ca.cross(w, ca.cross(w, l)), jdw)
        j_h = ca.vertcat(jv, jw)
        opts = {"cse": True}
        s_b = ca.mtimes(j_b, qd)
        # A kernel without the Jacobian among its outputs rotates the base-frame velocities
        # (J θ̇) into Σ0 instead of J (J_h θ̇ = R_b (J θ̇)): 2 x 15 operations, not 2 x 90. The
        # others, and the step, keep s_b and b above, which share the rotated J_h.
        v_h = ca.mtimes(rb, ca.mtimes(ex["J"][:3, :], qd))
        w_h = ca.mtimes(rb, ca.mtimes(ex["J"][3:, :], qd))
        lean = {
            "s_b": ca.vertcat(v_h - ca.cross(l, w_h), w_h),
            "b": ca.vertcat(jdv + ca.cross(jdw, l) + ca.cross(w_h, ca.cross(w_h, l)), jdw),
        }
        self.outputs = {
            "p_h": p_h,
            "R_h": r_h,
            "p_b": p_b,
            "R_b": r_b,
            "l": l,
            "J_h": j_h,
            "Jdot_qdot_h": ca.vertcat(jdv, jdw),
            "J_b": j_b,
            "b": b,
            "s_b": s_b,
            "D": ex["D"],
            "E": ex["E"],
        }
        """Every per-arm quantity the system Functions read, by its name in ``KERNELS``."""
        for kernel, (state, outs) in KERNELS.items():
            ins = [q, qd, geom] if state == "motion" else [q, geom]
            ex_k = self.outputs | (lean if not {"J_h", "J_b"} & set(outs) else {})
            setattr(
                self,
                kernel,
                ca.Function(
                    f"{name}_{kernel}",
                    ins,
                    [ex_k[o] for o in outs],
                    ["q", "qd", "geometry"] if state == "motion" else ["q", "geometry"],
                    list(outs),
                    opts,
                ),
            )
        jh, ls, lam = ca.SX.sym("J_h", 6, n), ca.SX.sym("l", 3), ca.SX.sym("damping")
        dbt = _stick_matrix(ls).T
        if n < 6:
            raise ValueError(f"arm type {name!r} has {n} joints; a rigid grasp needs >= 6")
        # P_i = J_i⁺ D_biᵀ alone (J⁺, H, and L of a six-joint arm); with the null-space
        # projector I − J_i⁺ J_i, a second solve with n right-hand sides, for L of a redundant one
        if n == 6:
            p_exact = ca.solve(jh, dbt)
            null_exact = ca.SX.zeros(n, n)
        else:
            jjt = ca.mtimes(jh, jh.T)
            p_exact = ca.mtimes(jh.T, ca.solve(jjt, dbt))
            null_exact = ca.DM.eye(n) - ca.mtimes(jh.T, ca.solve(jjt, jh))
        self.inverse = ca.Function(
            f"{name}_inverse", [jh, ls], [p_exact], ["J_h", "l"], ["P"], opts
        )
        self.inverse_null = ca.Function(
            f"{name}_inverse_null", [jh, ls], [p_exact, null_exact], ["J_h", "l"], ["P", "N"], opts
        )
        jjt_d = ca.mtimes(jh, jh.T) + lam**2 * ca.DM.eye(6)
        p_dls = ca.mtimes(jh.T, ca.solve(jjt_d, dbt))
        self.inverse_dls = ca.Function(
            f"{name}_inverse_dls", [jh, ls, lam], [p_dls], ["J_h", "l", "damping"], ["P"], opts
        )
        self._step_kernels(q, qd, geom, r_h, l, p_b, r_b, s_b, j_h, b, ex, opts)

    def _step_kernels(self, q, qd, geom, r_h, l, p_b, r_b, s_b, j_h, b, ex, opts):
        """The control step's per-arm kernels (one pass over the arm per step; D_i and E_i are
        never formed, docs/model.md#control-step-measure-and-control):

        ``step_measure(q, qd, geometry, f_h)``: what the object-level measurement needs (p_bi,
        R_bi, s_bi, the hand's wrench at the stick tip f_bi = D(l_i) R_hi f_hi, world axes,
        and the manipulability w_i), and the arm's *step terms*: its Jacobian and sticks, R_hi,
        the tip bias b_i, and the first half of its inverse dynamics (``joint_trig``: one
        sin/cos pair per joint; ``bias_state``: the forward pass at θ̈ = 0, which b_i also
        comes from; the friction torques), which the torque side reads back so that nothing
        of the arm is computed twice;
        ``step_solve(terms, sigma, w_p)``: the commanded joint acceleration
        θ̈* = P_i (w_p,i − b_i) + (I − J_i⁺ J_i) σ_i (P_i y = J_i⁺ D_biᵀ y, one solve with one
        right-hand side; P_i is never formed); ``step_solve_dls`` the same with the damped
        inverse J_iᵀ (J_i J_iᵀ + λ² I)⁻¹ at the hand origin in place of J_i⁺;
        ``step_outputs(terms, y_f, m_x, n_r)``, shared by both: the hand's share of the
        object's wrench in hand axes, f = R_hiᵀ D_bi⁻¹ (m_x + n_r), and τ_f,i = J_biᵀ y_f,i
        (J_biᵀ y = J_iᵀ D_bi⁻¹ y);
        ``step_rnea(terms, qdd, f_h)``: the second half of the inverse dynamics,
        D_i q̈ + E_i + J_iᵀ R_hi f_h (``SymbolicArm.rnea`` plus the stored friction);
        ``step_torque`` / ``step_torque_dls`` (MX): the solve, then one inverse dynamics at θ̈*,
        τ_pm,i = τ_p,i + τ_m,i = D_i θ̈* + E_i + J_biᵀ (m_x + n_r), and τ_f,i. The two share one
        ``step_rnea``, so its code is emitted once per arm type.

        A six-joint arm with a spherical wrist (``wrist_centre``) keeps its Jacobian at the
        wrist centre c instead, J_c = [[A, 0], [B, C]]: the exact solve is then two 3 x 3 ones
        (J_i⁻¹ D_biᵀ = J_c⁻¹ D(l_c)ᵀ with l_c = l_i − d from c to the tip, d from O_hi to c,
        since sticks compose, D(a) D(b) = D(a + b)), and w_i = |det A| |det C|.

        Long because the step's kernels share one symbolic pass over the arm (the recursion split at
        its linearity in q̈); cutting it would rebuild those expressions per kernel."""
        n, name = self.n, self.name
        centre = wrist_centre(self.model)
        self.spherical_wrist = centre is not None
        offset = self.spherical_wrist and bool(np.any(centre))
        friction = self.model.options.friction != "none"
        f_loc = ca.SX.sym("f_h", 6)
        f_b = ca.mtimes(
            _stick_matrix(l), ca.vertcat(ca.mtimes(r_h, f_loc[:3]), ca.mtimes(r_h, f_loc[3:]))
        )
        dyn = [ca.vec(r_h), b, ex["trig"], ca.vec(ex["bias_state"])]
        dyn += [ex["friction"]] if friction else []
        if self.spherical_wrist:
            d = ca.mtimes(r_h, ca.DM(centre)) if offset else ca.SX.zeros(3)
            jv_c = j_h[:3, :] - ca.mtimes(skew(d), j_h[3:, :])  # v_c = v_h + ω × d
            blocks = (jv_c[:, :3], j_h[3:, :3], j_h[3:, 3:])
            w = ca.fabs(_adjugate3(blocks[0])[1] * _adjugate3(blocks[2])[1])
            kin = [ca.vec(m) for m in blocks] + [l - d] + ([d] if offset else [])
        else:
            w = _manipulability(j_h)
            kin = [ca.vec(j_h), l]
        terms = ca.vertcat(*kin, *dyn)
        self.step_terms_size = terms.numel()
        self.step_measure = ca.Function(
            f"{name}_step_measure",
            [q, qd, geom, f_loc],
            [p_b, r_b, s_b, f_b, w, terms],
            ["q", "qd", "geometry", "f_h"],
            ["p_b", "R_b", "s_b", "f_b", "w", "terms"],
            opts,
        )
        # -- read the terms back
        t = ca.SX.sym("terms", self.step_terms_size)
        take = iter(ca.vertsplit(t, np.cumsum([0] + [k.numel() for k in kin + dyn]).tolist()))
        if self.spherical_wrist:
            a, bb, c = (ca.reshape(next(take), 3, 3) for _ in range(3))
            l_c = next(take)
            d = next(take) if offset else ca.SX.zeros(3)
            j_c = ca.blockcat([[a, ca.SX(3, 3)], [bb, c]])  # structural zeros
            j_hand = (
                ca.blockcat([[a + ca.mtimes(skew(d), bb), ca.mtimes(skew(d), c)], [bb, c]])
                if offset
                else j_c
            )
        else:
            j_c = j_hand = ca.reshape(next(take), 6, n)
            l_c = next(take)
        rh_m, bm, trig = ca.reshape(next(take), 3, 3), next(take), next(take)
        state = ca.reshape(next(take), BIAS_ROWS, n)
        fric = next(take) if friction else ca.SX(n, 1)
        l_h = l_c + d if self.spherical_wrist else l_c
        sig, lam = ca.SX.sym("sigma", n), ca.SX.sym("damping")
        w_p, y_f, m_x, n_r = (ca.SX.sym(nm, 6) for nm in ("w_p", "y_f", "m_x", "n_r"))

        def stick_t(lv, y):  # D(l)ᵀ y
            return ca.vertcat(y[:3] + ca.cross(lv, y[3:]), y[3:])

        def stick_inv(lv, y):  # D(l)⁻¹ y: a wrench at the tip moved to the other end
            return ca.vertcat(y[:3], y[3:] + ca.cross(lv, y[:3]))

        def rhs(lv, jac):  # D(l)ᵀ (w_p − b), less J σ for a redundant arm
            y = stick_t(lv, w_p - bm)
            return y - ca.mtimes(jac, sig) if n > 6 else y

        def solve_exact(y):  # J_c⁺ y: at the wrist centre two 3 x 3 solves
            if self.spherical_wrist:
                x1 = _solve3(a, y[:3])
                return ca.vertcat(x1, _solve3(c, y[3:] - ca.mtimes(bb, x1)))
            if n == 6:
                return ca.solve(j_c, y)
            return ca.mtimes(j_c.T, _cholesky_solve(ca.mtimes(j_c, j_c.T), y))

        jjt_d = ca.mtimes(j_hand, j_hand.T) + lam**2 * ca.DM.eye(6)

        def solve_dls(y):  # J_hᵀ (J_h J_hᵀ + λ² I)⁻¹ y
            return ca.mtimes(j_hand.T, _cholesky_solve(jjt_d, y))

        x_exact = solve_exact(rhs(l_c, j_c))
        x_dls = solve_dls(rhs(l_h, j_hand))
        names_in = ["terms", "sigma", "w_p", "y_f", "m_x", "n_r"]
        # Three SX kernels, so that the exact and damped steps share the code of everything but
        # the solve: the commanded acceleration (exact, damped) and the hand's share with τ_f.
        self.step_solve = ca.Function(
            f"{name}_step_solve",
            [t, sig, w_p],
            [x_exact + sig if n > 6 else x_exact],
            names_in[:3],
            ["qdd"],
            opts,
        )
        self.step_solve_dls = ca.Function(
            f"{name}_step_solve_dls",
            [t, sig, w_p, lam],
            [x_dls + sig if n > 6 else x_dls],
            names_in[:3] + ["damping"],
            ["qdd"],
            opts,
        )
        # the joint velocity of a tip twist s_bi, θ̇ = P_i s_bi (the friction compensation's
        # J⁺ u_d, arm by arm, from the step terms)
        s_tip = ca.SX.sym("s_b", 6)
        self.step_velocity = ca.Function(
            f"{name}_step_velocity",
            [t, s_tip],
            [solve_exact(stick_t(l_c, s_tip))],
            ["terms", "s_b"],
            ["qd"],
            opts,
        )
        self.step_velocity_dls = ca.Function(
            f"{name}_step_velocity_dls",
            [t, s_tip, lam],
            [solve_dls(stick_t(l_h, s_tip))],
            ["terms", "s_b", "damping"],
            ["qd"],
            opts,
        )
        share = stick_inv(l_h, m_x + n_r)  # at O_hi, world axes
        self.step_outputs = ca.Function(
            f"{name}_step_outputs",
            [t, y_f, m_x, n_r],
            [
                ca.vertcat(ca.mtimes(rh_m.T, share[:3]), ca.mtimes(rh_m.T, share[3:])),
                ca.mtimes(j_c.T, stick_inv(l_c, y_f)),
            ],
            ["terms", "y_f", "m_x", "n_r"],
            ["f_h", "tau_f"],
            opts,
        )
        qdd, f_hand = ca.SX.sym("qdd", n), ca.SX.sym("f_h", 6)
        self.step_rnea = ca.Function(
            f"{name}_step_rnea",
            [t, qdd, f_hand],
            [self.model.rnea(trig, state, qdd, f_hand) + fric],
            ["terms", "qdd", "f_h"],
            ["tau"],
            opts,
        )
        ins = [
            ca.MX.sym(nm, k.sparsity())
            for nm, k in zip(names_in, (t, sig, w_p, y_f, m_x, n_r), strict=True)
        ]
        lam_mx = ca.MX.sym("damping")
        f_mx, tau_f = self.step_outputs(ins[0], *ins[3:])
        for attr, x in (
            ("step_torque", self.step_solve(*ins[:3])),
            ("step_torque_dls", self.step_solve_dls(*ins[:3], lam_mx)),
        ):
            extra = [lam_mx] if attr.endswith("dls") else []
            setattr(
                self,
                attr,
                ca.Function(
                    f"{name}_{attr}",
                    ins + extra,
                    [self.step_rnea(ins[0], x, f_mx), tau_f],
                    names_in + ["damping"] * len(extra),
                    list(STEP_TORQUES),
                ),
            )


def _adjugate3(m):
    """(adj(m), det(m)) of a 3 x 3 m."""
    adj = ca.vertcat(
        ca.horzcat(
            m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1],
            m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2],
            m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1],
        ),
        ca.horzcat(
            m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2],
            m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0],
            m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2],
        ),
        ca.horzcat(
            m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0],
            m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1],
            m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0],
        ),
    )
    return adj, m[0, 0] * adj[0, 0] + m[0, 1] * adj[1, 0] + m[0, 2] * adj[2, 0]


def _solve3(m, y):
    """m⁻¹ y for a 3 x 3 m by its adjugate (Cramer): pivot-free, and exact in the sense that
    matters here, since the runtime leaves this path for the damped one near a singularity."""
    adj, det = _adjugate3(m)
    return ca.mtimes(adj, y) * (1 / det)


def _cholesky_solve(a, y):
    """a⁻¹ y for a symmetric positive-definite a (J Jᵀ + λ² I, or J Jᵀ of a redundant arm
    away from singularity) by Cholesky: no pivoting needed, as well conditioned as any solve
    with J Jᵀ, and cheaper than the symbolic QR of ``ca.solve``."""
    k = a.shape[0]
    low = [[None] * k for _ in range(k)]
    for j in range(k):
        low[j][j] = ca.sqrt(a[j, j] - sum((low[j][m] ** 2 for m in range(j)), 0))
        for i in range(j + 1, k):
            low[i][j] = (a[i, j] - sum((low[i][m] * low[j][m] for m in range(j)), 0)) / low[j][j]
    cols = []
    for c in range(y.shape[1]):
        z = []
        for i in range(k):  # L z = y
            z.append((y[i, c] - sum((low[i][m] * z[m] for m in range(i)), 0)) / low[i][i])
        x = [None] * k
        for i in reversed(range(k)):  # Lᵀ x = z
            x[i] = (z[i] - sum((low[m][i] * x[m] for m in range(i + 1, k)), 0)) / low[i][i]
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def _type_key(mount, gravity, options) -> tuple:
    arm = mount.arm
    return (arm.path, arm.name, tuple(np.round(gravity, 12)), options)


class SymbolicSystem:
    """CasADi Functions of the whole system, named as in the paper (see ``FUNCTIONS``).

    The Functions that depend on the object's inertial parameters (``PAYLOAD_FUNCTIONS``) take
    them as their last input ``payload`` (NPAYLOAD = 10: [m, c, I_xx, I_yy, I_zz, I_xy, I_xz,
    I_yz]); called without it they use ``payload_default``, the description's object."""

    FUNCTIONS = (
        "z",
        "u",
        "J",
        "Jdot_qdot",
        "Jpinv",
        "Jpinv_dls",
        "D_h",
        "D_e",
        "J_e",
        "M_a",
        "N_a",
        "H",
        "L",
        "L_dls",
        "sensor",
        "Psi",
        "arm_terms",
        "control",
        "control_dls",
        "velocity",
        "velocity_dls",
        "measure",
        "couple",
        "couple_control",
    )
    PAYLOAD_FUNCTIONS = (
        "M_a",
        "N_a",
        "H",
        "L",
        "L_dls",
        "sensor",
        "control",
        "control_dls",
        "measure",
        "control_at",
        "control_dls_at",
        "couple",
        "couple_control",
    )
    PAYLOAD_LAYOUT = PAYLOAD_LAYOUT

    def __init__(
        self, system: SystemDescription, options: SystemModelOptions = SystemModelOptions()
    ):
        self.system, self.options = system, options
        r, n = system.r, system.n
        self.r, self.n = r, n
        self.payload_default = system.object.payload()
        """The description's object as a payload vector (the default of every payload input)."""
        self.payload = ca.MX.sym("payload", NPAYLOAD)
        self._build_arm_types()
        self._build_rotation_kernels()
        th, dth, sig = ca.MX.sym("theta", n), ca.MX.sym("dtheta", n), ca.MX.sym("sigma", n)
        self.theta, self.dtheta, self.sigma = th, dth, sig
        # Each system Function reads its arms through the smallest kernel that has what it
        # needs (``KERNELS``; an MX call evaluates its whole per-arm Function).
        calls = self._call_arm_functions()
        r_a, u = self._build_kinematics(calls)
        self._build_object_dynamics(calls, r_a, u)
        lam = ca.MX.sym("damping")
        self._build_inverse_and_dynamics(calls, lam)
        f_h, acc_a = self._build_sensor_map(calls["motion"], r_a, u)
        self._build_selection()
        self._build_arm_terms(calls["hand_terms"])
        self._step_functions(f_h, acc_a, lam)
        self._attach_payload_default()

    def _attach_payload_default(self):
        """Wrap each Function with a payload input so that it may be called without it."""
        for name in self.PAYLOAD_FUNCTIONS:
            setattr(self, name, PayloadFunction(getattr(self, name), self.payload_default))

    # -- builders of __init__, in order -----------------------------------------------------
    def _build_arm_types(self):
        """One ``ArmType`` per distinct arm description and base-frame gravity, shared by every
        arm of that type; each arm's geometry input and joint slice."""
        system, options = self.system, self.options
        self.types: dict[tuple, ArmType] = {}
        self.arm_type: list[ArmType] = []
        for i, mount in enumerate(system.arms):
            g = system.base_gravity(i)
            key = _type_key(mount, g, options)
            if key not in self.types:
                # distinct types with one arm name get _1, _2, ...: never a name another type
                # already has (a file named puma560_1 next to two puma560 types)
                used = {t.name for t in self.types.values()}
                name, k = mount.arm.name, 0
                while name in used:
                    k += 1
                    name = f"{mount.arm.name}_{k}"
                self.types[key] = ArmType(SymbolicArm(mount.arm, options.arm_options(g)), name)
            self.arm_type.append(self.types[key])
        self.geometry = [ca.DM(geometry_vector(m.base, m.grasp)) for m in system.arms]
        self.slices = list(system.slices)

    def _build_rotation_kernels(self):
        """The rotation algebra of the object pose, as small SX Functions called per arm:
        ``_relative_log`` (log(R R_refᵀ)) and ``_object_pose`` (one Karcher step)."""
        rot, ref = ca.SX.sym("R", 3, 3), ca.SX.sym("R_ref", 3, 3)
        self._relative_log = ca.Function(  # log(R R_refᵀ), world axes, from R_ref to R
            "relative_log",
            [rot, ref],
            [log_so3(ca.mtimes(rot, ref.T))],
            ["R", "R_ref"],
            ["phi"],
            {"cse": True},
        )
        mean = ca.SX.sym("mean_log", 3)
        r_a_sx = ca.mtimes(exp_so3(mean), ref)  # one Karcher step from R_ref = R_b1
        self._object_pose = ca.Function(
            "object_pose",
            [mean, ref],
            [r_a_sx, log_so3(r_a_sx)],
            ["mean_log", "R_ref"],
            ["R_a", "phi_a"],
            {"cse": True},
        )

    def _call_arm_functions(self) -> dict[str, list[dict]]:
        """Every arm's kernels (``KERNELS``) called on its slice of the symbols: per kernel,
        per arm, a dict of named outputs."""
        th, dth = self.theta, self.dtheta
        calls = {}
        for kernel, (state, outs) in KERNELS.items():
            calls[kernel] = []
            for i, s in enumerate(self.slices):
                ins = [th[s], dth[s]] if state == "motion" else [th[s]]
                res = getattr(self.arm_type[i], kernel).call([*ins, ca.MX(self.geometry[i])])
                calls[kernel].append(dict(zip(outs, res, strict=True)))
        return calls

    def _build_kinematics(self, calls):
        """``z``, ``u`` (u = J θ̇ = Uᵀ D_h⁻ᵀ J_h θ̇), ``J``, ``Jdot_qdot`` (J̇θ̇ = Uᵀ b) and
        ``D_h``. Returns the measured R_a and u for the later builders."""
        th, dth = self.theta, self.dtheta
        pose = self._pose(calls["pose"])
        r_a = self._object_orientation([a["R_b"] for a in calls["motion"]])[0]
        u = self._apply_Ut([a["s_b"] for a in calls["motion"]])
        jdqd = self._apply_Ut([a["b"] for a in calls["tip_bias"]])
        jac = self._jacobian(calls["jacobian"])
        d_h = ca.diagcat(*[_stick_matrix(a["l"]) for a in calls["orientation"]])
        f = ca.Function
        self.z = f("z", [th], list(pose), ["theta"], ["z", "R_a", "p_a"])
        self.u = f("u", [th, dth], [u], ["theta", "dtheta"], ["u"])
        self.J = f("J", [th], [jac], ["theta"], ["J"])
        self.Jdot_qdot = f("Jdot_qdot", [th, dth], [jdqd], ["theta", "dtheta"], ["Jdot_qdot"])
        self.D_h = f("D_h", [th], [d_h], ["theta"], ["D_h"])
        return r_a, u

    def _build_object_dynamics(self, calls, r_a, u):
        """``M_a`` (M'_a), ``N_a`` (N'_a), ``D_e`` and ``J_e``."""
        r, th, dth, pl = self.r, self.theta, self.dtheta, self.payload
        r_a_pos = self._object_orientation([a["R_b"] for a in calls["orientation"]])[0]
        m_a_pos = self._object_inertia(r_a_pos)
        n_a = self._object_bias(r_a, u[3:6])
        m_a_prime = ca.diagcat(m_a_pos, ca.MX(6 * (r - 1), 6 * (r - 1)))
        n_a_prime = ca.vertcat(n_a, ca.MX(6 * (r - 1), 1))
        point = ca.DM(self.system.contact.point)
        l_e_pos = -ca.mtimes(r_a_pos, point)  # from O_e to O_a
        d_e = _stick_matrix(l_e_pos)
        j_e = ca.diagcat(d_e, ca.MX.eye(6 * (r - 1))) if r > 1 else d_e
        f = ca.Function
        self.D_e = f("D_e", [th], [d_e], ["theta"], ["D_e"])
        self.J_e = f("J_e", [th], [j_e], ["theta"], ["J_e"])
        self.M_a = f("M_a", [th, pl], [m_a_prime], ["theta", "payload"], ["M_a"])
        self.N_a = f("N_a", [th, dth, pl], [n_a_prime], ["theta", "dtheta", "payload"], ["N_a"])

    def _build_inverse_and_dynamics(self, calls, lam):
        """``Jpinv``, ``Jpinv_dls`` and ``H`` from the per-arm P_i (``ArmType.inverse``,
        ``inverse_dls``); ``L`` from ``terms`` and P_i (``_l_vector``); ``L_dls`` from the step's
        kernels (``_l_dls``)."""
        th, dth, sig, pl = self.theta, self.dtheta, self.sigma, self.payload
        jac, kin = calls["hand_jacobian"], calls["kinematics"]
        jpinv = self._jpinv([self.arm_type[i].inverse(a["J_h"], a["l"]) for i, a in enumerate(jac)])
        jpinv_dls = self._jpinv(
            [self.arm_type[i].inverse_dls(a["J_h"], a["l"], lam) for i, a in enumerate(jac)]
        )
        # H's M_a from the orientation of the same kernel's calls, so H calls one per arm
        m_a_kin = self._object_inertia(self._object_orientation([a["R_b"] for a in kin])[0])
        p_kin = [self.arm_type[i].inverse(a["J_h"], a["l"]) for i, a in enumerate(kin)]
        h_mat = self._h_matrix(kin, p_kin, m_a_kin)
        arms = calls["terms"]
        inv = [
            self.arm_type[i].inverse_null(a["J_h"], a["l"])
            if self.arm_type[i].n > 6
            else (self.arm_type[i].inverse(a["J_h"], a["l"]), None)
            for i, a in enumerate(arms)
        ]
        l_vec = self._l_vector(arms, inv)
        l_vec_dls = self._l_dls(lam)
        f = ca.Function
        self.Jpinv = f("Jpinv", [th], [jpinv], ["theta"], ["Jpinv"])
        self.Jpinv_dls = f("Jpinv_dls", [th, lam], [jpinv_dls], ["theta", "damping"], ["Jpinv"])
        self.H = f("H", [th, pl], [h_mat], ["theta", "payload"], ["H"])
        self.L = f("L", [th, dth, sig, pl], [l_vec], ["theta", "dtheta", "sigma", "payload"], ["L"])
        self.L_dls = f(
            "L_dls",
            [th, dth, sig, lam, pl],
            [l_vec_dls],
            ["theta", "dtheta", "sigma", "damping", "payload"],
            ["L"],
        )

    def _build_sensor_map(self, mot, r_a, u):
        """``sensor``: wrist wrenches (hand frames) -> h = [f_e; f_r] and f_a, with the
        object's part ``_object_measure`` shared with ``measure``. Returns the symbols f_h and
        ṡ_a."""
        r, th, dth = self.r, self.theta, self.dtheta
        f_h = ca.MX.sym("f_h", 6 * r)
        acc_a = ca.MX.sym("sdot_a", 6)
        q_b = []
        for i, a in enumerate(mot):
            f_loc = f_h[6 * i : 6 * i + 6]
            f_w = ca.vertcat(ca.mtimes(a["R_h"], f_loc[:3]), ca.mtimes(a["R_h"], f_loc[3:]))
            q_b.append(ca.mtimes(_stick_matrix(a["l"]), f_w))
        f_a = sum(q_b)
        f_r = [qb - q_b[-1] for qb in q_b[:-1]]
        self._object_measure = self._object_measure_function()
        f_e = self._object_measure(r_a, u[:6], f_a, acc_a, self.payload)[0]
        h_vec = ca.vertcat(f_e, *f_r)
        self.sensor = ca.Function(
            "sensor",
            [th, dth, f_h, acc_a, self.payload],
            [h_vec, f_a],
            ["theta", "dtheta", "f_h", "sdot_a", "payload"],
            ["h", "f_a"],
        )
        return f_h, acc_a

    def _build_selection(self):
        """``Psi``: the selection matrices in Σ0, from the contact frame R_e and the object
        frame R_a."""
        r_e, r_a_in = ca.MX.sym("R_e", 3, 3), ca.MX.sym("R_a", 3, 3)
        self.Psi = ca.Function(
            "Psi", [r_e, r_a_in], list(self._psi(r_e, r_a_in)), ["R_e", "R_a"], ["Psi", "Psi_bar"]
        )

    def _build_arm_terms(self, arms):
        """``arm_terms``: every arm's hand origin, J_h, J̇_hθ̇, D_i and E_i, stacked."""
        self.arm_terms = ca.Function(
            "arm_terms",
            [self.theta, self.dtheta],
            [
                ca.vertcat(*[a["p_h"] for a in arms]),
                ca.diagcat(*[a["J_h"] for a in arms]),
                ca.vertcat(*[a["Jdot_qdot_h"] for a in arms]),
                ca.diagcat(*[a["D"] for a in arms]),
                ca.vertcat(*[a["E"] for a in arms]),
            ],
            ["theta", "dtheta"],
            ["p_h", "J_h", "Jdot_qdot_h", "D", "E"],
        )

    # -- the control step: measure, then control from the step terms ------------------------
    def _step_functions(self, f_h, acc_a, lam):
        """``measure`` and ``control`` / ``control_dls`` (law (7) as products: nothing of size
        n x 6r is formed), split so that each arm is visited once per step for its kinematics
        and dynamics: ``measure`` calls every arm's ``step_measure`` and returns, beside z,
        R_a, u, h and w, the *step terms* (each arm's, then the object's OBJECT_TERMS), which
        ``control`` takes instead of θ, θ̇. Between the two the runtime forms x_p and x_f.

        The coupling through U: in ``measure`` per-arm sums and differences of 3- and
        6-vectors in the MX graph, the object pose by ``_pose`` and the object's terms by one
        SX Function of fixed size (``object_measure``),
        so that the code does not grow with r beyond the graph; in ``control`` one SX Function
        (``control_coupling``) of a handful of 6-vectors per arm."""
        r, th, dth, sig, pl = self.r, self.theta, self.dtheta, self.sigma, self.payload
        sizes = [at.step_terms_size for at in self.arm_type]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.terms_size = int(offsets[-1]) + OBJECT_TERMS
        # -- measure
        calls = [
            self.arm_type[i].step_measure(th[s], dth[s], self.geometry[i], f_h[6 * i : 6 * i + 6])
            for i, s in enumerate(self.slices)
        ]
        z, r_a, u, h_vec, obj = self._couple_graph([c[:4] for c in calls], acc_a, pl)
        terms = ca.vertcat(*[c[5] for c in calls], obj)
        self.measure = ca.Function(
            "measure",
            [th, dth, f_h, acc_a, pl],
            [z, r_a, u, h_vec, ca.vertcat(*[c[4] for c in calls]), terms],
            ["theta", "dtheta", "f_h", "sdot_a", "payload"],
            ["z", "R_a", "u", "h", "w", "terms"],
        )
        # -- control
        t = ca.MX.sym("terms", self.terms_size)
        x_p, x_f = ca.MX.sym("x_p", 6 * r), ca.MX.sym("x_f", 6 * r)
        self._coupling = self._control_coupling()
        w_p, y_f, m_x, n_r = self._coupling(t[int(offsets[-1]) :], x_p, x_f, pl)
        ins, names = [t, sig, x_p, x_f], ["terms", "sigma", "x_p", "x_f"]
        outs = list(STEP_TORQUES)
        for attr, extra in (("control", []), ("control_dls", [lam])):
            taus = [
                getattr(self.arm_type[i], "step_torque" + attr[7:])(
                    t[int(offsets[i]) : int(offsets[i + 1])],
                    sig[s],
                    w_p[6 * i : 6 * i + 6],
                    y_f[6 * i : 6 * i + 6],
                    m_x,
                    n_r,
                    *extra,
                )
                for i, s in enumerate(self.slices)
            ]
            setattr(
                self,
                attr,
                ca.Function(
                    attr,
                    ins + extra + [pl],
                    [ca.vertcat(*[tau[k] for tau in taus]) for k in range(len(outs))],
                    names + ["damping"] * len(extra) + ["payload"],
                    outs,
                ),
            )
        self._velocity_functions(t, offsets, lam)
        self._split_functions(acc_a, x_p, x_f, lam)
        # -- the same law from the state, for callers without a measurement (not emitted)
        zero = ca.MX.zeros(6 * r)
        tm = self.measure(th, dth, zero, ca.MX.zeros(6), pl)[5]
        self.control_at = ca.Function(
            "control_at",
            [th, dth, sig, x_p, x_f, pl],
            self.control(tm, sig, x_p, x_f, pl),
            ["theta", "dtheta", "sigma", "x_p", "x_f", "payload"],
            outs,
        )
        self.control_dls_at = ca.Function(
            "control_dls_at",
            [th, dth, sig, x_p, x_f, lam, pl],
            self.control_dls(tm, sig, x_p, x_f, lam, pl),
            ["theta", "dtheta", "sigma", "x_p", "x_f", "damping", "payload"],
            outs,
        )

    def _velocity_functions(self, t, offsets, lam):
        """``velocity`` / ``velocity_dls``: θ̇ = J⁺ u (damped: each J_i⁺ the damped inverse)
        from the step terms ``t``, arm by arm (the arm type's ``step_velocity`` on its tip twist
        s_bi = s_a + u_i, the last arm's s_a − Σ u_i: U⁻¹ u), the products ``Jpinv`` u without
        forming the n x 6r J⁺ or re-evaluating the kinematics (the runtime's friction
        compensation, at the reference u_d)."""
        r = self.r
        u = ca.MX.sym("u", 6 * r)
        rest = [u[6 + 6 * j : 12 + 6 * j] for j in range(r - 1)]
        tips = [u[:6] + rest[i] for i in range(r - 1)] + [u[:6] - sum(rest, ca.MX.zeros(6))]
        arms = [t[int(offsets[i]) : int(offsets[i + 1])] for i in range(r)]
        for attr, extra in (("velocity", []), ("velocity_dls", [lam])):
            qd = ca.vertcat(
                *[
                    getattr(self.arm_type[i], "step_" + attr)(arms[i], tips[i], *extra)
                    for i in range(r)
                ]
            )
            setattr(
                self,
                attr,
                ca.Function(
                    attr,
                    [t, u] + extra,
                    [qd],
                    ["terms", "u"] + ["damping"] * len(extra),
                    ["dtheta"],
                ),
            )

    def _couple_graph(self, tips: list, acc_a, pl):
        """The object-level part of ``measure`` from each arm's (p_bi, R_bi, s_bi, f_bi): z and
        R_a (``_pose``), u = [s_a; s_bi − s_a], h = [f_e; f_bi − f_br] and the object's step
        terms. One graph for ``measure`` and ``couple``, so that the split step computes the
        same numbers as the single-board one, operation for operation."""
        r = self.r
        z, r_a, _ = self._pose([{"p_b": c[0], "R_b": c[1]} for c in tips])
        s_b, f_b = [c[2] for c in tips], [c[3] for c in tips]
        s_a = sum(s_b) / r
        f_e, obj = self._object_measure(r_a, s_a, sum(f_b), acc_a, pl)
        u = ca.vertcat(s_a, *[s_b[i] - s_a for i in range(r - 1)])
        h_vec = ca.vertcat(f_e, *[f_b[i] - f_b[-1] for i in range(r - 1)])
        return z, r_a, u, h_vec, obj

    def _split_functions(self, acc_a, x_p, x_f, lam):
        """The step split one board per arm (docs/model.md#one-board-per-arm): per arm i
        ``arm_split[i]`` = {"measure": step_measure at arm i's geometry, "torque",
        "torque_dls": step_torque(_dls)}, and the object-level ``couple`` (``_couple_graph``
        from the r arms' (p_b, R_b, s_b, f_b)) and ``couple_control`` (``control_coupling``).
        Thin MX graphs over the per-type SX kernels that ``measure`` and ``control`` call, so
        nothing is derived or emitted twice."""
        r, pl = self.r, self.payload
        p_b, r_b = ca.MX.sym("p_b", 3, r), ca.MX.sym("R_b", 9, r)
        s_b, f_b = ca.MX.sym("s_b", 6, r), ca.MX.sym("f_b", 6, r)
        tips = [(p_b[:, i], ca.reshape(r_b[:, i], 3, 3), s_b[:, i], f_b[:, i]) for i in range(r)]
        z, r_a, u, h_vec, obj = self._couple_graph(tips, acc_a, pl)
        self.couple = ca.Function(
            "couple",
            [p_b, r_b, s_b, f_b, acc_a, pl],
            [z, r_a, u, h_vec, obj],
            ["p_b", "R_b", "s_b", "f_b", "sdot_a", "payload"],
            ["z", "R_a", "u", "h", "object"],
        )
        obj_in = ca.MX.sym("object", OBJECT_TERMS)
        self.couple_control = ca.Function(
            "couple_control",
            [obj_in, x_p, x_f, pl],
            self._coupling(obj_in, x_p, x_f, pl),
            ["object", "x_p", "x_f", "payload"],
            ["w_p", "y_f", "m_x", "n_r"],
        )
        self.arm_split = []
        for i, at in enumerate(self.arm_type):
            q, qd, f_loc = ca.MX.sym("q", at.n), ca.MX.sym("qd", at.n), ca.MX.sym("f_h", 6)
            t = ca.MX.sym("terms", at.step_terms_size)
            sig = ca.MX.sym("sigma", at.n)
            w_p, y_f, m_x, n_r = (ca.MX.sym(nm, 6) for nm in ("w_p", "y_f", "m_x", "n_r"))
            ins = [t, sig, w_p, y_f, m_x, n_r]
            names = ["terms", "sigma", "w_p", "y_f", "m_x", "n_r"]
            outs = list(STEP_TORQUES)
            qdd, f_hand = ca.MX.sym("qdd", at.n), ca.MX.sym("f_h", 6)
            self.arm_split.append(
                {
                    "measure": ca.Function(
                        f"arm{i}_measure",
                        [q, qd, f_loc],
                        at.step_measure(q, qd, self.geometry[i], f_loc),
                        ["q", "qd", "f_h"],
                        ["p_b", "R_b", "s_b", "f_b", "w", "terms"],
                    ),
                    "torque": ca.Function(f"arm{i}_torque", ins, at.step_torque(*ins), names, outs),
                    "torque_dls": ca.Function(
                        f"arm{i}_torque_dls",
                        ins + [lam],
                        at.step_torque_dls(*ins, lam),
                        names + ["damping"],
                        outs,
                    ),
                    "rnea": ca.Function(
                        f"arm{i}_rnea",
                        [t, qdd, f_hand],
                        [at.step_rnea(t, qdd, f_hand)],
                        ["terms", "qdd", "f_h"],
                        ["tau"],
                    ),
                }
            )

    def _object_measure_function(self) -> ca.Function:
        """SX, of fixed size: from R_a, the mean tip twist s_a, the resultant f_a, ṡ_a and the
        payload to f_e = D(l_e)⁻¹ (f_a − M_a ṡ_a − N_a) and the object's step terms [vec(R_a);
        ω_a; l_e]: the sensor map's object part, for ``sensor`` and ``measure`` alike. The
        per-arm sums and differences stay in the MX graph, so the straight-line code does not
        grow with r."""
        r_a = ca.SX.sym("R_a", 3, 3)
        s_a, f_a, acc = (ca.SX.sym(nm, 6) for nm in ("s_a", "f_a", "sdot_a"))
        pl = ca.SX.sym("payload", NPAYLOAD)
        m_a, rho = object_inertia(r_a, pl)
        n_a = object_bias(m_a, rho, s_a[3:6], pl, self.system.gravity)
        l_e = -ca.mtimes(r_a, ca.DM(self.system.contact.point))
        f_e = ca.mtimes(_stick_matrix(-l_e), f_a - ca.mtimes(m_a, acc) - n_a)
        obj = ca.vertcat(ca.vec(r_a), s_a[3:6], l_e)
        return ca.Function(
            "object_measure",
            [r_a, s_a, f_a, acc, pl],
            [f_e, obj],
            ["R_a", "s_a", "f_a", "sdot_a", "payload"],
            ["f_e", "object"],
            {"cse": True},
        )

    def _control_coupling(self) -> ca.Function:
        """SX: the object's step terms, x_p, x_f and the payload to each arm's
        w_p,i = (U⁻ᵀ x_p)_i and y_f,i = (U J_e x_f)_i, and the shared m_x = M_a x_p,a / r and
        n_r = N_a / r (M_a, N_a from R_a, ω_a and the payload)."""
        r = self.r
        obj = ca.SX.sym("object", OBJECT_TERMS)
        x_p, x_f = ca.SX.sym("x_p", 6 * r), ca.SX.sym("x_f", 6 * r)
        pl = ca.SX.sym("payload", NPAYLOAD)
        r_a, w_a, l_e = ca.reshape(obj[:9], 3, 3), obj[9:12], obj[12:15]
        m_a, rho = object_inertia(r_a, pl)
        n_a = object_bias(m_a, rho, w_a, pl, self.system.gravity)
        m_x = ca.mtimes(m_a, x_p[:6]) / r
        y_f = self._apply_U(ca.vertcat(ca.mtimes(_stick_matrix(l_e), x_f[:6]), x_f[6:]))
        return ca.Function(
            "control_coupling",
            [obj, x_p, x_f, pl],
            [ca.vertcat(*self._apply_Uinv_t(x_p)), ca.vertcat(*y_f), m_x, n_a / r],
            ["object", "x_p", "x_f", "payload"],
            ["w_p", "y_f", "m_x", "n_r"],
            {"cse": True},
        )

    def _apply_Uinv_t(self, y):
        """U⁻ᵀ [y_a; y_r] per arm: y_a + y_r,i (i < r), y_a − Σ_j y_r,j (i = r)."""
        r = self.r
        y_a, y_r = y[:6], [y[6 * (j + 1) : 6 * (j + 2)] for j in range(r - 1)]
        return [y_a + yr for yr in y_r] + [y_a - sum(y_r[1:], y_r[0]) if y_r else y_a]

    def _apply_U(self, y):
        """U [y_a; y_r] per arm: y_a / r + y_r,i − S / r (i < r), y_a / r − S / r, S = Σ y_r,j."""
        r = self.r
        y_a, y_r = y[:6], [y[6 * (j + 1) : 6 * (j + 2)] for j in range(r - 1)]
        common = (y_a - sum(y_r[1:], y_r[0])) / r if y_r else y_a / r
        return [common + yr for yr in y_r] + [common]

    def _object_bias(self, r_a, w_a):
        """N_a at O_a for the symbolic payload (``object_bias``)."""
        m_a, rho = object_inertia(r_a, self.payload)
        return object_bias(m_a, rho, w_a, self.payload, self.system.gravity)

    def _tips_object_bias(self, r_b: list, w_b: list):
        """N_a at the tips' R_a (``_object_orientation`` of the R_bi) and the mean of the tips'
        angular velocities w_bi, as L and the damped L take it."""
        r_a = self._object_orientation(r_b)[0]
        return self._object_bias(r_a, sum(w_b) / self.r)

    def _object_inertia(self, r_a):
        """M_a at O_a for the symbolic payload (``object_inertia``)."""
        return object_inertia(r_a, self.payload)[0]

    def _pose(self, arms):
        """z = [p_a; φ_a; p_r], R_a, p_a: positions averaged, orientations by one Karcher step
        (see rotation.py), differences as p_bi − p_a and log(R_bi R_aᵀ). The logarithms are
        calls of one small SX Function per arm and the object's orientation one of fixed size,
        so the code of every Function built on this stays O(r) in calls, not in inlined
        rotation algebra."""
        r = self.r
        r_b = [a["R_b"] for a in arms]
        p_b = [a["p_b"] for a in arms]
        r_a, phi_a = self._object_orientation(r_b)
        p_a = sum(p_b) / r
        z = [p_a, phi_a]
        for i in range(r - 1):
            z += [p_b[i] - p_a, self._relative_log(r_b[i], r_a)]
        return ca.vertcat(*z), r_a, p_a

    def _object_orientation(self, r_b: list):
        """(R_a, φ_a) from the arms' R_bi: one Karcher step from R_b1 (see ``_pose``)."""
        mean_log = sum((self._relative_log(rb, r_b[0]) for rb in r_b[1:]), ca.MX.zeros(3))
        return self._object_pose(mean_log / self.r, r_b[0])

    # -- block algebra through U ------------------------------------------------------------
    def _apply_Ut(self, tips: list):
        """[s_a; s_r] = Uᵀ w: the mean of the tip vectors, then each but the last minus it."""
        mean = sum(tips) / self.r
        return ca.vertcat(mean, *[t - mean for t in tips[:-1]])

    def _jacobian(self, arms):
        r = self.r
        rows = [ca.horzcat(*[a["J_b"] / r for a in arms])]
        for j in range(r - 1):
            rows.append(
                ca.horzcat(
                    *[a["J_b"] * ((1.0 if i == j else 0.0) - 1.0 / r) for i, a in enumerate(arms)]
                )
            )
        return ca.vertcat(*rows)

    def _jpinv(self, ps: list):
        r = self.r
        rows = []
        for i, p in enumerate(ps):
            blocks = [p] + [
                p * ((1.0 if i == j else 0.0) - (1.0 if i == r - 1 else 0.0)) for j in range(r - 1)
            ]
            rows.append(ca.horzcat(*blocks))
        return ca.vertcat(*rows)

    def _h_matrix(self, arms, ps, m_a):
        r = self.r
        rows = []
        for i, (a, p) in enumerate(zip(arms, ps, strict=True)):
            dp = ca.mtimes(a["D"], p)
            blocks = [dp + ca.mtimes(a["J_b"].T, m_a) / r]
            blocks += [
                dp * ((1.0 if i == j else 0.0) - (1.0 if i == r - 1 else 0.0)) for j in range(r - 1)
            ]
            rows.append(ca.horzcat(*blocks))
        return ca.vertcat(*rows)

    def _l_vector(self, arms, inverses):
        """L_i = E_i − D_i P_i b_i + D_i (I − J_i⁺ J_i) σ_i + J_biᵀ N_a / r (module
        docstring), N_a at the same calls' R_a and mean angular velocity."""
        r = self.r
        n_a = self._tips_object_bias(
            [a["R_b"] for a in arms],
            [
                ca.mtimes(a["J_b"][3:, :], self.dtheta[s])
                for a, s in zip(arms, self.slices, strict=True)
            ],
        )
        out = []
        for a, (p, null), s in zip(arms, inverses, self.slices, strict=True):
            term = a["E"] - ca.mtimes(a["D"], ca.mtimes(p, a["b"])) + ca.mtimes(a["J_b"].T, n_a) / r
            if null is not None:  # square arms have no null space
                term = term + ca.mtimes(a["D"], ca.mtimes(null, self.sigma[s]))
            out.append(term)
        return ca.vertcat(*out)

    def _l_dls(self, lam):
        """The damped L as the step's τ_pm at x_p = 0, x_f = 0 (τ_pm = H x_p + L,
        docs/model.md#control-step-measure-and-control): per arm ``step_measure`` at f_h = 0
        then ``step_torque_dls`` at w_p = y_f = m_x = 0, n_r = N_a / r, i.e.
        L_i = D_i θ̈⁰ + E_i + J_biᵀ N_a / r with θ̈⁰ = −P_i b_i + (I − J_i⁺ J_i) σ_i (damped) by
        the second half of the inverse dynamics: neither D_i, E_i nor P_i is formed. N_a is at
        the tips' R_a and mean angular velocity. Calling ``step_torque_dls`` whole, not its
        solve, leaves the step's kernels called from one place each, as the C compiler
        inlines them. (The exact L stays on P_i: the step's exact solve, by 3 x 3 adjugates
        for a spherical wrist, differs from it by up to 4e-11 at ill-conditioned joint draws
        and is not finite at an exact singularity, where the QR of P_i is.)"""
        r, z6 = self.r, ca.MX.zeros(6)
        tips = [
            self.arm_type[i].step_measure(self.theta[s], self.dtheta[s], self.geometry[i], z6)
            for i, s in enumerate(self.slices)
        ]
        n_r = self._tips_object_bias([c[1] for c in tips], [c[2][3:6] for c in tips]) / r
        out = []
        for i, (c, s) in enumerate(zip(tips, self.slices, strict=True)):
            out.append(
                self.arm_type[i].step_torque_dls(c[5], self.sigma[s], z6, z6, z6, n_r, lam)[0]
            )
        return ca.vertcat(*out)

    def _psi(self, r_e, r_a):
        """Ψ = diag(A_e S_e A_eᵀ, A_a S_i A_aᵀ) and Ψ̄ = I − Ψ (docs/model.md#selection-matrices)."""
        sys_ = self.system
        blocks = []
        for k in range(2):
            blocks.append(
                ca.mtimes(ca.mtimes(r_e, ca.diag(ca.DM(sys_.s_e[3 * k : 3 * k + 3]))), r_e.T)
            )
        for k in range(2 * (self.r - 1)):
            blocks.append(
                ca.mtimes(ca.mtimes(r_a, ca.diag(ca.DM(sys_.s_i[3 * k : 3 * k + 3]))), r_a.T)
            )
        psi = ca.diagcat(*blocks)
        return psi, ca.MX.eye(6 * self.r) - psi

    # -- numeric conveniences ---------------------------------------------------------------
    def closed_chain_dynamics(self, theta, dtheta, tau, f_e=None, payload=None) -> ChainDynamics:
        """The rigid closed chain's forward dynamics at (θ, θ̇) under τ and f_e (None: zero):
        θ̈, ṡ_a, f_a and f_r (``forward_dynamics.ChainDynamics``) for arms of any n_i ≥ 6,
        with no σ input (docs/model.md#redundant-arms-forward-dynamics; payload None: the
        description's)."""
        return closed_chain_dynamics(
            self, self.system.joint_counts, theta, dtheta, tau, f_e, payload
        )


def symbolic_system(
    system: SystemDescription, options: SystemModelOptions = SystemModelOptions()
) -> SymbolicSystem:
    """The CasADi model of a multi-arm system (see ``SymbolicSystem``)."""
    return SymbolicSystem(system, options)
