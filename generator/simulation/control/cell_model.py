"""The whole cell as one sampled linear loop: every arm, the object, the law (7) and the observer.

One concept: the closed loop of the realistic cell about its home state, with nothing left out
that acts in the loop — every hand's task-space inertia at its grasp point O_a with the joints'
friction there, the 6D grasp spring–dampers to the object, the object (the plant's mass), the
environment's spring at O_e, and the law as the runtime computes it: the encoders' difference
and low-pass, the wrist filter, z_c / u_c / h_c through U⁻¹ (means and differences), the pose
PD through H Ψ, the force PI and K_v through Jᵀ J_e Ψ̄, the joint disturbance observer with its
torque history, and the samples of delay. The directional loops of ``loop_model`` are its
one-direction cuts; this model keeps the arms' different inertias, the coupling of internal and
object motion and the hands' rotations about O_a, which those cuts split apart.

Coordinates (world axes at home; small displacements, six per body at O_a)
    x_i  hand i's grasp frame G_i (position of its origin, which sits at O_a when the grasp
         spring is relaxed; rotation vector), x_o the object frame Σa.  Plant:
            Λ_i ẍ_i = F_i − B_i ẋ_i − f_i,   f_i = K (x_i − x_o) + C (ẋ_i − ẋ_o)
            M_o ẍ_o = Σ_i f_i + J_eᵀ-mapped environment force at O_e
    with Λ_i the tip inertia Λ_b (rotor inertia included), B_i = X_i B X_iᵀ the joints'
    linearised friction (``loop_model.Operating.joint_damping``), K = diag(k_t, k_r),
    C = diag(c_t, c_r) (the profile's), M_o the plant's spatial inertia at O_a (description
    × the profile's object factor) and the environment k_e, c_e along world z at O_e.
    The wrist sensors measure f_i (the wrench each hand puts on the object, at O_a).

The law in these coordinates (runtime_law.c; docs/model.md#control-step-measure-and-control)
    z_a = mean x_i, z_r,i = x_i − z_a; u the same of the estimated velocities v̂_i;
    h: f_e = D(−l_e) Σ f̃_i, f_r,i = f̃_i − f̃_r (f̃ the wrist-filtered wrenches);
    x_p = Ψ [K_p e_z + K_d e_u + K_iz I_z],   x_f = Ψ̄ [K_f e_h + K_i I + K_v e_u],
    I ← I + T e_h,   I_z ← I_z + T Ψ e_z (the object's pose integral);
    F_i = (Λ_i + M_a / r) x_p,a + (1/r) D(l_e) x_f,e + (V x_f,r)_i − d̂_i
    (Λ_i and M_a the model's: M_a the described object), applied δ samples later; the
    observer per hand: d̂_i ← d̂_i + β (Λ_i (v̂_i − v̂_i⁻)/T + f_i⁻ − ½ (F_i,k−1−δ + F_i,k−2−δ) − d̂_i).
    References are zero for stability and margins (they do not depend on them: linear about
    home); ``closed_B_ref`` takes the object's (the tracking term, ``tracking``).

Assumptions: the home configuration for the whole experiment (inertias do not change much
along the presets' moves); six-joint or redundant arms through their tip inertia (self-motion
not modelled: the null-space posture term is decoupled from the task); the link-mass mismatch
(±10 %, seeded) left out; saturation, anti-windup and the observer's clamp inactive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import force_loop as fl
from .loop_model import CellDirections, Operating


def _lever_map(l: np.ndarray) -> np.ndarray:
    """D(l): a wrench [f; m] at a point to the point −l from it: [f; m + l × f]."""
    D = np.eye(6)
    D[3:, :3] = fl._skew(l)
    return D


def internal_map(r: int) -> np.ndarray:
    """(6(r−1), 6r): the hands' wrenches to the internal wrench as the law forms it (h_r,i =
    f_i − f_r, i < r) and the targets measure it (the harness's f_r, ``metrics``: the norm
    over its r − 1 blocks)."""
    D = np.hstack([np.eye(r - 1), -np.ones((r - 1, 1))])
    return np.kron(D, np.eye(6))


def object_inertia(system, factor: float = 1.0) -> np.ndarray:
    """The object's 6×6 spatial inertia at O_a (world axes at home), mass and inertia × factor."""
    from ...reference.closed_chain import home_object_pose

    R = home_object_pose(system)[:3, :3]
    m = float(system.object.mass) * factor
    c = R @ np.asarray(system.object.com, dtype=float)
    Ic = R @ np.asarray(system.object.inertia, dtype=float) @ R.T * factor
    S = fl._skew(c)
    return np.block([[m * np.eye(3), -m * S], [m * S, Ic - m * S @ S]])


@dataclass(frozen=True)
class Law:
    """The law's gains and selection along the cell (6-vectors: force/translation rows then
    moment/rotation rows), as ``gains.Gains`` holds them."""

    kp: np.ndarray
    kd: np.ndarray
    kf: np.ndarray
    ki: np.ndarray
    kv: np.ndarray
    kf_internal: np.ndarray
    ki_internal: np.ndarray
    kv_internal: np.ndarray
    ki_z: np.ndarray
    s_e: np.ndarray
    """1 = motion controlled (world axes: the contact frame at home is the world's)."""
    wrist_hz: float | None
    dob_hz: float
    velocity_lag: float = 0.0
    """s: the runtime's ``u_lag`` (e_u against u_d − u_lag u̇_d)."""

    @classmethod
    def of(cls, gains) -> Law:
        def six(p):
            return np.repeat(np.asarray(p, dtype=float), 3)

        return cls(
            kp=six(gains.kp),
            kd=six(gains.kd),
            kf=six(gains.kf),
            ki=six(gains.ki),
            kv=six(gains.kv),
            kf_internal=six(gains.kf_internal),
            ki_internal=six(gains.ki_internal),
            kv_internal=six(gains.kv_internal),
            ki_z=six(gains.ki_z),
            s_e=np.asarray(gains.s_e, dtype=float),
            wrist_hz=gains.filter_hz if gains.filter_hz > 0 else None,
            dob_hz=float(gains.dob_hz),
            velocity_lag=float(gains.velocity_lag),
        )


@dataclass
class CellLoop:
    """The cell's closed loop (module docstring). ``step`` is one period in the runtime's order
    (with ``w``, the loop broken at the plant input); ``closed_A`` its matrix; ``radius`` /
    ``stable``."""

    cd: CellDirections
    law: Law
    op: Operating
    model_object: np.ndarray
    """The controller's M_a (the described object)."""
    plant_object: np.ndarray
    """The plant's M_o."""
    contact_lever: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """l_e, O_a → O_e (world), for the environment and J_e."""
    environment: bool = False
    controller: tuple | None = None
    """``controller_matrices`` of an equal law (same gains, period, delay, inertias), reused."""

    def __post_init__(self):
        op, cd = self.op, self.cd
        r = self.r = len(cd.cell.tip)
        self.T = op.T
        self.delay = op.latency - 1
        lam = [np.asarray(L) for L in cd.cell.tip]
        B = cd.tip_damping(op.joint_damping(cd))
        K = np.diag([op.grasp.k_t] * 3 + [op.grasp.k_r] * 3)
        c_t, c_r = op.grasp_damping(cd.cell)
        C = np.diag([c_t] * 3 + [c_r] * 3)
        nb = 6 * (r + 1)
        M = np.zeros((nb, nb))
        Kg = np.zeros((nb, nb))
        Cg = np.zeros((nb, nb))
        for i in range(r):
            a, o = slice(6 * i, 6 * i + 6), slice(6 * r, 6 * r + 6)
            M[a, a] = lam[i]
            Cg[a, a] += B[i]
            for S, G in ((Kg, K), (Cg, C)):
                S[a, a] += G
                S[a, o] -= G
                S[o, a] -= G
                S[o, o] += G
        M[6 * r :, 6 * r :] = self.plant_object
        if self.environment:
            De = _lever_map(self.contact_lever)
            ez = np.zeros((6, 1))
            ez[2, 0] = 1.0
            P = De @ ez  # the environment's z force at O_e, at O_a
            Kg[6 * r :, 6 * r :] += op.k_env * P @ P.T
            Cg[6 * r :, 6 * r :] += op.c_env * P @ P.T
        Minv = np.linalg.inv(M)
        A = np.block([[np.zeros((nb, nb)), np.eye(nb)], [-Minv @ Kg, -Minv @ Cg]])
        # inputs: the hands' tip forces F (6r), then a wrench on the object at O_a (6: what
        # the law's object model misses, ``payload_residual``)
        Bc = np.vstack([np.zeros((nb, 6 * r + 6)), Minv[:, : 6 * r + 6]])
        # outputs: the wrist wrenches f_i (6r), the hands' x_i (6r), their ẋ_i (6r)
        Cf = np.zeros((6 * r, 2 * nb))
        for i in range(r):
            a = slice(6 * i, 6 * i + 6)
            Cf[a, 6 * i : 6 * i + 6] = K
            Cf[a, 6 * r : 6 * r + 6] = -K
            Cf[a, nb + 6 * i : nb + 6 * i + 6] = C
            Cf[a, nb + 6 * r : nb + 6 * r + 6] = -C
        Cx = np.hstack([np.eye(6 * r, nb), np.zeros((6 * r, nb))])
        Cv = np.hstack([np.zeros((6 * r, nb)), np.eye(6 * r, nb)])
        self.A_plant, self.B_plant = A, Bc[:, : 6 * r]  # continuous, state [x; ẋ] (tests)
        G = fl.zoh(A, Bc, np.vstack([Cf, Cx, Cv]), op.T)
        self._Ad, self._Bd, self._C = G.A, G.B[:, : 6 * r], G.C
        self._Bd_object = G.B[:, 6 * r :]
        """The held object wrench's input matrix (plant state)."""
        self._lam = lam
        self._wrist = (
            1.0
            if self.law.wrist_hz is None
            else -math.expm1(-2.0 * math.pi * self.law.wrist_hz * op.T)
        )
        n6 = 6 * r
        self.n_plant, self.n_outputs = G.A.shape[0], G.C.shape[0]
        sizes = {
            "u": n6 * (self.delay + 2),
            "filter": n6,
            "integral": n6,
            "z_integral": 6,
            "x_prev": n6,
            "v_prev": n6,
            "f_prev": n6,
            "dob": n6,
        }
        self._layout, i = {"plant": slice(0, self.n_plant)}, self.n_plant
        for name, n in sizes.items():
            self._layout[name] = slice(i, i + n)
            i += n
        self.n = i
        self.n_controller = i - self.n_plant

    def _command(self, y: np.ndarray, s: np.ndarray, ref: np.ndarray | None = None):
        """(the new tip forces F (r, 6), the state parts the step keeps) from the plant's
        outputs y and the state s (only its controller parts are read); ``ref`` the object's
        references [z_d; u_d; du_d] (18,: displacement from home, twist, its derivative;
        None: zero), the internal ones zero."""
        L, r, law, T = self._layout, self.r, self.law, self.T
        z_d, u_d, du_d = (np.zeros(6),) * 3 if ref is None else np.split(np.asarray(ref), 3)
        u_d = u_d - law.velocity_lag * du_d  # e_u's reference, delayed as v̂ is (u_lag)
        f, x, v = (y[k * 6 * r : (k + 1) * 6 * r].reshape(r, 6) for k in range(3))
        x_prev = s[L["x_prev"]].reshape(r, 6)
        v_prev = s[L["v_prev"]].reshape(r, 6)
        if self.op.velocity_tau is None:
            vh = v
        else:
            alpha = T / (T + self.op.velocity_tau)
            vh = v_prev + alpha * ((x - x_prev) / T - v_prev)
        filt = s[L["filter"]].reshape(r, 6)
        filt = filt + self._wrist * (f - filt)
        # h_c, z_c, u_c through U⁻¹ (means and differences)
        De = _lever_map(self.contact_lever)
        De_inv = _lever_map(-self.contact_lever)
        h_e = De_inv @ filt.sum(axis=0)
        h_r = filt[:-1] - filt[-1]
        z_a, u_a = x.mean(axis=0), vh.mean(axis=0)
        u_r = vh[:-1] - u_a
        e_h = -np.concatenate([h_e, h_r.reshape(-1)])
        integral = s[L["integral"]] + T * e_h
        I_e, I_r = integral[:6], integral[6:].reshape(r - 1, 6)
        psi = law.s_e
        z_integral = s[L["z_integral"]] + T * psi * (z_d - z_a)
        x_pa = psi * (law.kp * (z_d - z_a) + law.kd * (u_d - u_a) + du_d + law.ki_z * z_integral)
        x_fe = (1.0 - psi) * (law.kf * e_h[:6] + law.ki * I_e + law.kv * (u_d - u_a))
        x_fr = (
            law.kf_internal * e_h[6:].reshape(r - 1, 6)
            + law.ki_internal * I_r
            + law.kv_internal * (-u_r)
        )
        shared = self.model_object @ x_pa / r + De @ x_fe / r
        mean_fr = x_fr.sum(axis=0) / r
        F = np.empty((r, 6))
        for i in range(r):
            F[i] = self._lam[i] @ x_pa + shared - mean_fr + (x_fr[i] if i < r - 1 else 0.0)
        # the observer, per hand in tip coordinates
        dob = s[L["dob"]].reshape(r, 6)
        uh = s[L["u"]].reshape(self.delay + 2, r, 6)
        if law.dob_hz > 0.0:
            f_prev = s[L["f_prev"]].reshape(r, 6)
            acc = (vh - v_prev) / T
            raw = np.array([self._lam[i] @ acc[i] for i in range(r)]) + f_prev
            raw = raw - 0.5 * (uh[self.delay] + uh[self.delay + 1])
            beta = -math.expm1(-2.0 * math.pi * law.dob_hz * T)
            dob = dob + beta * (raw - dob)
        else:
            dob = np.zeros_like(dob)
        u = F - dob
        keep = dict(
            f=f, x=x, vh=vh, filt=filt, integral=integral, z_integral=z_integral, dob=dob, uh=uh
        )
        return u, keep

    def step(self, s: np.ndarray, w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(next state, the tip forces applied over this period (6r)); with ``w`` (6r) the
        plant takes w instead (the loop broken at its input)."""
        L = self._layout
        out, applied = self._controller_update(self._C @ s[L["plant"]], s)
        p = applied if w is None else w
        out[L["plant"]] = self._Ad @ s[L["plant"]] + self._Bd @ p
        return out, applied

    def _controller_update(
        self, y: np.ndarray, s: np.ndarray, ref: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(the next state with its plant part zero, the applied tip forces) from the plant's
        outputs y and the controller parts of s: the runtime's step (``ref`` as ``_command``)."""
        L = self._layout
        u, k = self._command(y, s, ref)
        uh = k["uh"]
        applied = (uh[self.delay - 1] if self.delay >= 1 else u).reshape(-1)
        out = np.zeros_like(s)
        out[L["u"]] = np.concatenate([u[None], uh[:-1]]).reshape(-1)
        out[L["filter"]] = k["filt"].reshape(-1)
        out[L["integral"]] = k["integral"]
        out[L["z_integral"]] = k["z_integral"]
        out[L["x_prev"]] = k["x"].reshape(-1)
        out[L["v_prev"]] = k["vh"].reshape(-1)
        out[L["f_prev"]] = k["f"].reshape(-1)
        out[L["dob"]] = k["dob"].reshape(-1)
        return out, applied

    def controller_matrices(self) -> tuple[np.ndarray, ...]:
        """(K_cy, K_cc, K_ay, K_ac): the law's next controller state and applied forces,
        linear in the plant outputs y and the controller state c, probed off the step once
        (they do not depend on the plant: friction, grasp and object change only Ad, Bd)."""
        if self.controller is None:
            ny, nc, npl = self.n_outputs, self.n_controller, self.n_plant
            M = np.zeros((nc + 6 * self.r, ny + nc))
            for j in range(ny + nc):
                y, s = np.zeros(ny), np.zeros(self.n)
                if j < ny:
                    y[j] = 1.0
                else:
                    s[npl + j - ny] = 1.0
                nxt, applied = self._controller_update(y, s)
                M[:, j] = np.r_[nxt[npl:], applied]
            self.controller = (M[:nc, :ny], M[:nc, ny:], M[nc:, :ny], M[nc:, ny:])
        return self.controller

    def closed_B_ref(self) -> np.ndarray:
        """The closed loop's input matrix of the object's references [z_d; u_d; du_d] (the
        state's next value is closed_A s + closed_B_ref ρ), probed off the step as
        ``controller_matrices``."""
        npl = self.n_plant
        M = np.zeros((self.n - npl + 6 * self.r, 18))
        for j in range(18):
            ref = np.zeros(18)
            ref[j] = 1.0
            nxt, applied = self._controller_update(np.zeros(self.n_outputs), np.zeros(self.n), ref)
            M[:, j] = np.r_[nxt[npl:], applied]
        Kcr, Kar = M[: self.n - npl], M[self.n - npl :]
        return np.vstack([self._Bd @ Kar, Kcr])

    def closed_A(self) -> np.ndarray:
        """The closed loop's matrix [[Ad + Bd K_ay C, Bd K_ac], [K_cy C, K_cc]]."""
        Kcy, Kcc, Kay, Kac = self.controller_matrices()
        C = self._C
        A = np.block([[self._Ad + self._Bd @ Kay @ C, self._Bd @ Kac], [Kcy @ C, Kcc]])
        return self._pin_unused(A)

    def _pin_unused(self, A: np.ndarray) -> np.ndarray:
        """Integrals of components the selection never uses do not feed back; they are
        marginal (eigenvalue 1) without being unstable. Zero their self-loop (their value is
        not seen)."""
        L, r, law = self._layout, self.r, self.law
        used = np.concatenate(
            [
                ((1.0 - law.s_e) * law.ki) != 0.0,
                np.tile(law.ki_internal != 0.0, r - 1),
            ]
        )
        idx = np.arange(L["integral"].start, L["integral"].stop)[~used]
        A[idx, :] = 0.0
        z_used = (law.s_e * law.ki_z) != 0.0
        A[np.arange(L["z_integral"].start, L["z_integral"].stop)[~z_used], :] = 0.0
        return A

    def radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_A()))))

    def stable(self) -> bool:
        return self.radius() < 1.0 - 1e-9


def cell_loop(
    system, gains, op: Operating, environment: bool | None = None, cd=None, controller=None
) -> CellLoop:
    """The ``CellLoop`` of a system description with ``gains`` at the operating point ``op``;
    the environment (a scale under the description's contact point O_e) when the gains push
    (any K_f, K_i, K_v or a force-controlled S_e row), unless ``environment`` says;
    ``controller`` the ``controller_matrices`` of a loop with the same law and period."""
    from ...reference.closed_chain import home_object_pose
    from .loop_model import cell_directions

    cd = cd or cell_directions(system)
    pushing = any(x == 0 for x in gains.s_e) or any(gains.kf) or any(gains.ki) or any(gains.kv)
    env = pushing if environment is None else environment
    R_a = home_object_pose(system)[:3, :3]
    lever = R_a @ np.asarray(system.contact.point, dtype=float)
    return CellLoop(
        cd,
        Law.of(gains),
        op,
        model_object=object_inertia(system),
        plant_object=object_inertia(system, op.object_factor),
        contact_lever=lever,
        environment=env,
        controller=controller,
    )


__all__ = ["CellLoop", "Law", "cell_loop", "object_inertia"]
