"""The control step composed from Pinocchio-codegen kernels, a contestant of ``multiarm bench``
(issue 15).

The same runtime step (``runtime_c``'s ``<prefix>_ctrl_step``, unchanged) on a generated folder
``<system>_pcg`` in which only ``measure``, ``control`` and ``control_dls`` are replaced, by MX
graphs that take every per-arm quantity from Pinocchio's code generation:

* ``measure``: per arm, the Pinocchio-codegen bundle (T, J, J̇θ̇, D, E in the arm's base frame,
  ``pin_codegen``), then one SX Function of the law (``_arm_measure``) that forms from them
  what the object level needs (p_bi, R_bi, s_bi, f_bi = D(l_i) R_hi f_hi and the
  manipulability, docs/model.md#control-step-measure-and-control) and the arm's step terms;
  then the model's own object level, ``couple`` (inlined: the same graph as the generated
  ``measure``'s);
* ``control``: the model's ``couple_control`` (inlined), then per arm one SX Function of law
  (7)'s rows (``_arm_torque``): τ_p,i = D_i P_i w_p,i + J_biᵀ m_x, τ_f,i = J_biᵀ y_f,i,
  τ_m,i = E_i − D_i P_i b_i + J_biᵀ n_r with P_i y = J_i⁻¹ D_biᵀ y, solved at the wrist centre
  as two 3 × 3 solves (the generated step's algebra, so that the comparison isolates the
  per-arm kernels); ``control_dls`` the same with J_iᵀ (J_i J_iᵀ + λ² I)⁻¹ at the hand.

Everything else of the folder (the header, the typed wrappers, the other functions) is the
generated one, by ``codegen.emit.generate_system`` itself, so the folder compiles with the
runtime like any other; the Pinocchio kernels are emitted inside it by the same CasADi code
generator. Six-joint arms with a spherical wrist only (the bench's PUMA 560 systems).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..codegen import emit
from ..model.symbolic_arm import wrist_centre
from ..model.symbolic_system import GEOMETRY_SIZE, SymbolicSystem


class ComposedStepUnavailable(ValueError):
    """The composed step cannot be built for this model (said in one line)."""


def _cross_mat(v):
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0)
    )


def _stick_t(lv, y):
    """D(l)ᵀ y = [y_v + l × y_w; y_w] (docs/model.md#stick-maps)."""
    return ca.vertcat(y[:3] + ca.cross(lv, y[3:]), y[3:])


def _stick_inv(lv, y):
    """D(l)⁻¹ y = [y_v; y_w + l × y_v]."""
    return ca.vertcat(y[:3], y[3:] + ca.cross(lv, y[:3]))


def _solve3(a, y):
    """a⁻¹ y for a 3 × 3 a, by its adjugate (rows: cross products of a's columns)."""
    c0, c1, c2 = a[:, 0], a[:, 1], a[:, 2]
    adj = ca.horzcat(ca.cross(c1, c2), ca.cross(c2, c0), ca.cross(c0, c1)).T
    return ca.mtimes(adj, y) / ca.dot(c0, ca.cross(c1, c2))


def _det3(a):
    return ca.dot(a[:, 0], ca.cross(a[:, 1], a[:, 2]))


class _ArmLaw:
    """The two SX Functions of law (7)'s per-arm part for one arm type (module docstring). The
    arm's step terms: the wrist-centre Jacobian blocks A, B, C (J_c = [[A, 0], [B, C]]), l_c
    (wrist centre to O_a), d (hand to wrist centre), D, E and the tip bias b."""

    def __init__(self, arm_type, name: str):
        n = arm_type.n
        centre = wrist_centre(arm_type.model)
        if n != 6 or centre is None:
            raise ComposedStepUnavailable(
                f"arm type {arm_type.name}: the composed step needs six joints and a spherical "
                "wrist"
            )
        t, jac, jd = ca.SX.sym("T", 4, 4), ca.SX.sym("J", 6, n), ca.SX.sym("Jdot_qdot", 6)
        dm, em, qd = ca.SX.sym("D", n, n), ca.SX.sym("E", n), ca.SX.sym("qd", n)
        geom, f_loc = ca.SX.sym("geometry", GEOMETRY_SIZE), ca.SX.sym("f_h", 6)
        rb, pb = ca.reshape(geom[0:9], 3, 3), geom[9:12]
        l_hand, rg = geom[12:15], ca.reshape(geom[15:24], 3, 3)
        r_h = ca.mtimes(rb, t[:3, :3])
        p_h = ca.mtimes(rb, t[:3, 3]) + pb
        jv, jw = ca.mtimes(rb, jac[:3, :]), ca.mtimes(rb, jac[3:, :])
        jdv, jdw = ca.mtimes(rb, jd[:3]), ca.mtimes(rb, jd[3:])
        lv = ca.mtimes(r_h, l_hand)  # stick O_hi -> O_a, world axes
        w = ca.mtimes(jw, qd)
        s_b = ca.vertcat(jv - ca.mtimes(_cross_mat(lv), jw), jw) @ qd  # J_bi θ̇
        b = ca.vertcat(jdv + ca.cross(jdw, lv) + ca.cross(w, ca.cross(w, lv)), jdw)
        f_w = ca.vertcat(ca.mtimes(r_h, f_loc[:3]), ca.mtimes(r_h, f_loc[3:]))
        f_b = ca.vertcat(f_w[:3], f_w[3:] - ca.cross(lv, f_w[:3]))  # D(l) R_h f_h
        d = ca.mtimes(r_h, ca.DM(centre))
        jv_c = jv - ca.mtimes(_cross_mat(d), jw)  # v_c = v_h + ω × d
        blocks = (jv_c[:, :3], jw[:, :3], jw[:, 3:])
        manip = ca.fabs(_det3(blocks[0]) * _det3(blocks[2]))
        terms = ca.vertcat(*[ca.vec(m) for m in blocks], lv - d, d, ca.vec(dm), em, b)
        self.size = terms.numel()
        self.measure = ca.Function(
            f"{name}_arm_measure",
            [t, jac, jd, dm, em, qd, geom, f_loc],
            [p_h + lv, ca.mtimes(r_h, rg), s_b, f_b, manip, terms],
            ["T", "J", "Jdot_qdot", "D", "E", "qd", "geometry", "f_h"],
            ["p_b", "R_b", "s_b", "f_b", "w", "terms"],
            {"cse": True},
        )
        # -- law (7)'s rows from the terms
        tm = ca.SX.sym("terms", self.size)
        a, bb, c = (ca.reshape(tm[9 * k : 9 * k + 9], 3, 3) for k in range(3))
        l_c, d = tm[27:30], tm[30:33]
        dm = ca.reshape(tm[33 : 33 + n * n], n, n)
        em, b = tm[33 + n * n : 33 + n * n + n], tm[33 + n * n + n :]
        w_p, y_f, m_x, n_r = (ca.SX.sym(nm, 6) for nm in ("w_p", "y_f", "m_x", "n_r"))
        lam = ca.SX.sym("damping")
        j_c = ca.blockcat([[a, ca.SX(3, 3)], [bb, c]])

        def jbt(y):  # J_bᵀ y = J_cᵀ D(l_c)⁻¹ y
            return ca.mtimes(j_c.T, _stick_inv(l_c, y))

        def torques(x):
            return [
                ca.mtimes(dm, x[:, 0]) + jbt(m_x),
                jbt(y_f),
                em - ca.mtimes(dm, x[:, 1]) + jbt(n_r),
            ]

        y = ca.horzcat(_stick_t(l_c, w_p), _stick_t(l_c, b))
        x1 = _solve3(a, y[:3, :])
        x_exact = ca.vertcat(x1, _solve3(c, y[3:, :] - ca.mtimes(bb, x1)))
        # damped: J_hᵀ (J_h J_hᵀ + λ² I)⁻¹ D(l)ᵀ y at the hand, J_h = D(d)ᵀ J_c, l = l_c + d
        j_h = ca.vertcat(j_c[:3, :] + ca.mtimes(_cross_mat(d), j_c[3:, :]), j_c[3:, :])
        l_h = l_c + d
        y_h = ca.horzcat(_stick_t(l_h, w_p), _stick_t(l_h, b))
        gram = ca.mtimes(j_h, j_h.T) + lam**2 * ca.DM.eye(6)
        x_dls = ca.mtimes(j_h.T, ca.solve(gram, y_h))
        ins, names = [tm, w_p, y_f, m_x, n_r], ["terms", "w_p", "y_f", "m_x", "n_r"]
        outs = ["tau_p", "tau_f", "tau_m"]
        self.torque = ca.Function(
            f"{name}_arm_torque", ins, torques(x_exact), names, outs, {"cse": True}
        )
        self.torque_dls = ca.Function(
            f"{name}_arm_torque_dls",
            ins + [lam],
            torques(x_dls),
            names + ["damping"],
            outs,
            {"cse": True},
        )


def _ordered(outs: dict, names: list[str], what: str) -> list:
    missing = [nm for nm in names if nm not in outs]
    if missing:
        raise ComposedStepUnavailable(
            f"the model's {what} has outputs {missing} that the composed step does not form"
        )
    return [outs[nm] for nm in names]


def composed_functions(model: SymbolicSystem, bundles: dict) -> dict[str, ca.Function]:
    """``measure``, ``control`` and ``control_dls`` of ``model`` with every per-arm quantity
    from ``bundles`` (arm type name -> the Pinocchio-codegen bundle Function q, q̇ -> T, J,
    J̇θ̇, D, E), with the model's input and output names; plus the new terms size.

    Long because the three step functions are composed from the same per-arm bundle outputs; split,
    each would rebuild them."""
    if not all(hasattr(model, f) for f in ("couple", "couple_control", "control_dls")):
        raise ComposedStepUnavailable("the model has no couple, couple_control or control_dls")
    laws = {}
    for at in model.arm_type:
        if at.name not in laws:
            laws[at.name] = _ArmLaw(at, f"pcg_{at.name}")
        if at.name not in bundles:
            raise ComposedStepUnavailable(f"no Pinocchio-codegen bundle for arm type {at.name}")
    m_in = dict(zip(model.measure.name_in(), model.measure.mx_in(), strict=True))
    th, dth, f_h = m_in["theta"], m_in["dtheta"], m_in["f_h"]
    arms = []
    for i, (at, s) in enumerate(zip(model.arm_type, model.slices, strict=True)):
        pin = bundles[at.name](th[s], dth[s])
        arms.append(laws[at.name].measure(*pin, dth[s], model.geometry[i], f_h[6 * i : 6 * i + 6]))
    z, r_a, u, h, obj = model.couple.call(
        [
            ca.horzcat(*[a[0] for a in arms]),
            ca.horzcat(*[ca.vec(a[1]) for a in arms]),
            ca.horzcat(*[a[2] for a in arms]),
            ca.horzcat(*[a[3] for a in arms]),
            m_in["sdot_a"],
            m_in["payload"],
        ],
        True,
        False,
    )
    sizes = [laws[at.name].size for at in model.arm_type]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    outs = {
        "z": z,
        "R_a": r_a,
        "u": u,
        "h": h,
        "w": ca.vertcat(*[a[4] for a in arms]),
        "terms": ca.vertcat(*[a[5] for a in arms], obj),
    }
    out = {
        "measure": ca.Function(
            "measure",
            list(m_in.values()),
            _ordered(outs, model.measure.name_out(), "measure"),
            list(m_in),
            model.measure.name_out(),
        ),
        "terms_size": int(offsets[-1]) + obj.numel(),
        "arm_terms": sizes,
    }
    for attr in ("control", "control_dls"):
        f = getattr(model, attr)
        names = list(f.name_in())
        c_in = {nm: ca.MX.sym(nm, *f.size_in(k)) for k, nm in enumerate(names)}
        c_in["terms"] = ca.MX.sym("terms", out["terms_size"])
        t = c_in["terms"]
        w_p, y_f, m_x, n_r = model.couple_control.call(
            [t[int(offsets[-1]) :], c_in["x_p"], c_in["x_f"], c_in["payload"]], True, False
        )
        extra = [c_in["damping"]] if attr == "control_dls" else []
        taus = []
        for i, at in enumerate(model.arm_type):
            kernel = getattr(laws[at.name], "torque" + attr[7:])
            taus.append(
                kernel(
                    t[int(offsets[i]) : int(offsets[i + 1])],
                    w_p[6 * i : 6 * i + 6],
                    y_f[6 * i : 6 * i + 6],
                    m_x,
                    n_r,
                    *extra,
                )
            )
        tau = {
            nm: ca.vertcat(*[x[k] for x in taus])
            for k, nm in enumerate(("tau_p", "tau_f", "tau_m"))
        }
        tau["tau_pm"] = tau["tau_p"] + tau["tau_m"]  # a control that returns the two as one
        out[attr] = ca.Function(
            attr, list(c_in.values()), _ordered(tau, f.name_out(), attr), names, f.name_out()
        )
    return out


class _Delegate:
    """An object with some attributes replaced, everything else read from ``base``."""

    def __init__(self, base, replaced: dict):
        self._base, self._replaced = base, replaced

    def __getattr__(self, name: str):
        if name in self._replaced:
            return self._replaced[name]
        return getattr(self._base, name)


def _composed_model(model: SymbolicSystem, replaced: dict) -> _Delegate:
    """``model`` with its step functions, terms size and each arm type's terms size replaced
    (the header's NTERMS_ARM<i> and NOBJECT follow the composed layout). Only ``ctrl_step``'s
    path is composed: the folder's per-arm entry points (board split, the observer's
    ``arm<i>_rnea``) still read the model's own terms layout, so the bench runs the composed
    step with the observer off and on one board."""
    proxies: dict[int, _Delegate] = {}  # one per arm type, as the model shares them
    for at, n in zip(model.arm_type, replaced["arm_terms"], strict=True):
        proxies.setdefault(id(at), _Delegate(at, {"step_terms_size": n}))
    arm_type = [proxies[id(at)] for at in model.arm_type]
    keep = ("measure", "control", "control_dls", "terms_size")
    return _Delegate(model, {"arm_type": arm_type, **{k: replaced[k] for k in keep}})


def generate_composed(system, bundles: dict, prefix: str) -> emit.GenerationResult:
    """The generated folder of ``system`` (files in memory) with the composed step functions,
    under ``prefix``: ``codegen.emit.generate_system`` given the composed model."""
    model = SymbolicSystem(system)
    composed = _composed_model(model, composed_functions(model, bundles))
    return emit.generate_system(system, None, prefix=prefix, model=composed)
