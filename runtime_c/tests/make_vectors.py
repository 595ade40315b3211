#!/usr/bin/env python3
"""Reference values of each term of the hybrid law (7) for the C runtime's unit test.

For a handful of states, parameter sets and references, evaluates through the Python model
(``SymbolicSystem(load_system(name))``, CasADi, matrix forms: H, J, J_e, L, Psi, sensor, ...)
and numpy the step that ``<prefix>_ctrl_step`` computes, written out independently of the C
runtime and of the generated product kernels (docs/model.md#hybrid-control-law-7):

    e_z  = [p_d - p_c ; log(exp(phi_d) exp(phi_c)^T) ; ...]   (rotation-error vectors, B_a = I)
    e_u  = u_d - u_c,  e_h = h_d - h_c
    int  = clamp(int_0 + e_h dt, +-integral_max)
    tau_p = H Psi [K_p e_z + K_d e_u + du_d]
    tau_f = J^T J_e (I - Psi) [K_f e_h + K_i int + K_v e_u + h_d]
    tau_m = L(theta, dtheta, 0)
    tau   = clamp(tau_p + tau_f + tau_m, +-tau_max)

(the runtime reports tau_pm = tau_p + tau_m, which the generated control computes as one
inverse dynamics per arm, and tau_f)

with H = D J^+ + J^T M'_a (J^+ replaced by the damped inverse when an arm's manipulability
sqrt(det(J_i J_i^T)) is below the threshold), Psi = diag(R_e S_e R_e^T (twice), R_a S_i R_a^T
(2(r-1) times)) built in numpy and checked against the model's Psi.

    python runtime_c/tests/make_vectors.py [--generated DIR] [--system NAME] --out FILE.h

``cases(model, manifest)`` and ``reference(model, case)`` are reused by tests/test_runtime.py.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

# status bits of multiarm_runtime.h
SATURATED, DAMPED, INTEGRAL_CLAMPED = 1, 2, 4


# ---- rotations (numpy) -----------------------------------------------------------------------


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def exp_so3(phi):
    phi = np.asarray(phi, dtype=float)
    t = np.linalg.norm(phi)
    k = skew(phi)
    if t < 1e-9:
        return np.eye(3) + k + 0.5 * k @ k
    return np.eye(3) + np.sin(t) / t * k + (1 - np.cos(t)) / t**2 * k @ k


def log_so3(rot):
    v = 0.5 * np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    s = np.linalg.norm(v)
    c = np.clip(0.5 * (np.trace(rot) - 1), -1, 1)
    theta = np.arctan2(s, c)
    return v * (1 + theta**2 / 6 if s < 1e-12 else theta / s)


def rotation_error(phi_d, phi_c):
    """log(exp(phi_d) exp(phi_c)^T): the rotation taking the measured to the desired
    orientation, world axes."""
    return log_so3(exp_so3(phi_d) @ exp_so3(phi_c).T)


def random_rotation(rng, max_angle=np.pi * 0.95):
    phi = rng.normal(size=3)
    return exp_so3(phi / np.linalg.norm(phi) * rng.uniform(0, max_angle))


# ---- the law --------------------------------------------------------------------------------


def psi(r_e, r_a, s_e, s_i, r):
    """Psi = diag(R_e S_e R_e^T (positions), R_e S_e R_e^T (orientations), R_a S_i,k R_a^T ...)."""
    blocks = [r_e @ np.diag(np.asarray(s_e[3 * k : 3 * k + 3], float)) @ r_e.T for k in range(2)]
    blocks += [
        r_a @ np.diag(np.asarray(s_i[3 * k : 3 * k + 3], float)) @ r_a.T for k in range(2 * (r - 1))
    ]
    p = np.zeros((6 * r, 6 * r))
    for k, b in enumerate(blocks):
        p[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = b
    return p


def _np(x):
    return np.array(x, dtype=float)


def _vec(x):
    return np.array(x, dtype=float).ravel()


def reference(model, case: dict) -> dict:
    """Every term of one control step (see the module docstring) for one case: parameters
    kp, kd, kf, ki, kv, s_e, s_i, R_e (3x3), dt, tau_max, integral_max, manipulability_min,
    damping, integral0; inputs theta, dtheta, f_h, z_d, u_d, du_d, h_d."""
    c = case
    r, n = model.r, model.n
    th, dth = _vec(c["theta"]), _vec(c["dtheta"])
    z_c, r_a, _ = model.z(th)
    z_c, r_a = _vec(z_c), _np(r_a)
    u_c = _vec(model.u(th, dth))
    h_c, _ = model.sensor(th, dth, c["f_h"], np.asarray(c["du_d"])[:6])
    h_c = _vec(h_c)
    _, j_h, _, d_blk, _ = model.arm_terms(th, dth)
    j_h, d_blk = _np(j_h), _np(d_blk)
    w = np.zeros(r)
    for i, s in enumerate(model.slices):
        ji = j_h[6 * i : 6 * i + 6, s]
        w[i] = np.sqrt(max(np.linalg.det(ji @ ji.T), 0.0))
    damped = bool(np.any(w < c["manipulability_min"]))
    # errors
    e_z = np.zeros(6 * r)
    for k in range(r):
        e_z[6 * k : 6 * k + 3] = c["z_d"][6 * k : 6 * k + 3] - z_c[6 * k : 6 * k + 3]
        e_z[6 * k + 3 : 6 * k + 6] = rotation_error(
            c["z_d"][6 * k + 3 : 6 * k + 6], z_c[6 * k + 3 : 6 * k + 6]
        )
    e_u = np.asarray(c["u_d"]) - u_c
    e_h = np.asarray(c["h_d"]) - h_c
    raw = np.asarray(c["integral0"]) + e_h * c["dt"]
    integral = np.clip(raw, -np.asarray(c["integral_max"]), np.asarray(c["integral_max"]))
    clamped = bool(np.any(np.abs(raw) > np.asarray(c["integral_max"])))
    # selection and the three terms, through the model's matrices
    p = psi(c["R_e"], r_a, c["s_e"], c["s_i"], r)
    a_p = c["kp"] * e_z + c["kd"] * e_u + c["du_d"]
    a_f = c["kf"] * e_h + c["ki"] * integral + c["kv"] * e_u + c["h_d"]
    jac = _np(model.J(th))
    m_a = _np(model.M_a(th))
    if damped:
        jp = _np(model.Jpinv_dls(th, c["damping"]))
        tau_m = _vec(model.L_dls(th, dth, np.zeros(n), c["damping"]))
    else:
        jp = _np(model.Jpinv(th))
        tau_m = _vec(model.L(th, dth, np.zeros(n)))
    h_mat = d_blk @ jp + jac.T @ m_a
    if not damped:
        assert np.allclose(h_mat, _np(model.H(th)), rtol=1e-9, atol=1e-9)
    tau_p = h_mat @ p @ a_p
    tau_f = jac.T @ _np(model.J_e(th)) @ (np.eye(6 * r) - p) @ a_f
    total = tau_p + tau_f + tau_m
    tau_max = np.asarray(c["tau_max"])
    tau = np.clip(total, -tau_max, tau_max)
    status = (
        (SATURATED if np.any(np.abs(total) > tau_max) else 0)
        | (DAMPED if damped else 0)
        | (INTEGRAL_CLAMPED if clamped else 0)
    )
    return {
        "z_c": z_c,
        "R_a": r_a,
        "u_c": u_c,
        "h_c": h_c,
        "manipulability": w,
        "e_z": e_z,
        "e_u": e_u,
        "e_h": e_h,
        "Psi": p,
        "tau_pm": tau_p + tau_m,
        "tau_p": tau_p,
        "tau_f": tau_f,
        "tau_m": tau_m,
        "tau": tau,
        "integral": integral,
        "status": status,
    }


# ---- the cases ------------------------------------------------------------------------------


def default_params(model) -> dict:
    """The defaults of <prefix>_ctrl_init (runtime_c/src/runtime_params.c)."""
    r, n = model.r, model.n
    nu = 6 * r
    return {
        "kp": np.full(nu, 400.0),
        "kd": np.full(nu, 40.0),
        "kf": np.full(nu, 1.0),
        "ki": np.full(nu, 5.0),
        "kv": np.zeros(nu),
        "s_e": np.array([1, 1, 0, 1, 1, 1]),
        "s_i": np.zeros(max(nu - 6, 1), dtype=int),
        "R_e": np.eye(3),
        "dt": 0.007,
        "tau_max": np.full(n, 500.0),
        "integral_max": np.full(nu, 50.0),
        "manipulability_min": 0.01,
        "damping": 0.05,
        "integral0": np.zeros(nu),
    }


def _state(model, rng, spread=0.3):
    sys_ = model.system
    lo = np.array([j.lower for m in sys_.arms for j in m.arm.joints], dtype=float)
    hi = np.array([j.upper for m in sys_.arms for j in m.arm.joints], dtype=float)
    theta = np.clip(sys_.home + rng.uniform(-spread, spread, model.n), lo + 1e-3, hi - 1e-3)
    return theta, rng.normal(scale=0.5, size=model.n)


def _inputs(model, rng, theta, dtheta):
    r = model.r
    z_c = _vec(model.z(theta)[0])
    z_d = z_c.copy()
    for k in range(r):
        z_d[6 * k : 6 * k + 3] += rng.uniform(-0.02, 0.02, 3)
        z_d[6 * k + 3 : 6 * k + 6] = log_so3(
            exp_so3(rng.uniform(-0.1, 0.1, 3)) @ exp_so3(z_c[6 * k + 3 : 6 * k + 6])
        )
    return {
        "theta": theta,
        "dtheta": dtheta,
        "f_h": 10 * rng.normal(size=6 * r),
        "z_d": z_d,
        "u_d": 0.3 * rng.normal(size=6 * r),
        "du_d": rng.normal(size=6 * r),
        "h_d": 10 * rng.normal(size=6 * r),
    }


def cases(model, seed: int = 5) -> list[dict]:
    """The named cases of the test: defaults; random gains, selection and contact frame;
    forced damped inverse; a near-singular wrist; saturation; integral clamping."""
    rng = np.random.default_rng(seed)
    r, n = model.r, model.n
    nu = 6 * r
    out = []

    def add(name, params, theta, dtheta):
        c = dict(default_params(model))
        c.update(params)
        c.update(_inputs(model, rng, theta, dtheta))
        c["name"] = name
        out.append(c)

    add("defaults", {}, *_state(model, rng))
    add(
        "random_gains_selection_frame",
        {
            "kp": rng.uniform(0, 900, nu),
            "kd": rng.uniform(0, 60, nu),
            "kf": rng.uniform(0, 3, nu),
            "ki": rng.uniform(0, 20, nu),
            "kv": rng.uniform(0, 10, nu),
            "s_e": rng.integers(0, 2, 6),
            "s_i": rng.integers(0, 2, max(nu - 6, 1)),
            "R_e": random_rotation(rng),
            "dt": 0.004,
            "integral0": rng.uniform(-5, 5, nu),
            "tau_max": np.full(n, 1e4),
        },
        *_state(model, rng),
    )
    add(
        "forced_damped",
        {
            "manipulability_min": 1e3,
            "damping": 0.08,
            "integral0": rng.uniform(-1, 1, nu),
            "tau_max": np.full(n, 1e4),
        },
        *_state(model, rng),
    )
    theta, dtheta = _state(model, rng, 0.1)
    wrist = [s.start + 4 for s, t in zip(model.slices, model.arm_type, strict=True) if t.n >= 6]
    theta[wrist[0]] = 1e-3  # wrist of arm 0 nearly singular: w below the default 0.01
    add(
        "near_singular_wrist",
        {"s_i": np.ones(max(nu - 6, 1), dtype=int), "tau_max": np.full(n, 1e4)},
        theta,
        dtheta,
    )
    add("saturated", {"tau_max": np.full(n, 5.0)}, *_state(model, rng))
    add(
        "integral_clamped",
        {
            "integral_max": np.full(nu, 0.02),
            "integral0": np.full(nu, 0.019) * np.sign(rng.normal(size=nu)),
            "tau_max": np.full(n, 1e4),
        },
        *_state(model, rng),
    )
    return out


# ---- the C header -----------------------------------------------------------------------------


def _c_array(values, fmt=repr) -> str:
    return (
        "{"
        + ", ".join(fmt(float(v)) if fmt is repr else fmt(v) for v in np.ravel(values, order="F"))
        + "}"
    )


def load_model(generated: Path, system: str | None = None):
    from generator.description.system import load_system
    from generator.model.symbolic_system import SymbolicSystem, SystemModelOptions

    manifest = json.loads((generated / "manifest.json").read_text(encoding="utf-8"))
    if system is None:
        src = (manifest.get("inputs") or [{}])[0].get("path", "")  # the system file first
        system = src[len("preset:") :] if src.startswith("preset:") else manifest["system"]
    opts = SystemModelOptions(**manifest.get("model_options", {}))
    return SymbolicSystem(load_system(system), opts), manifest


REAL_FIELDS = (
    "kp",
    "kd",
    "kf",
    "ki",
    "kv",
    "R_e",
    "tau_max",
    "integral_max",
    "integral0",
    "theta",
    "dtheta",
    "f_h",
    "z_d",
    "u_d",
    "du_d",
    "h_d",
)
EXPECTED = (
    "z_c",
    "R_a",
    "u_c",
    "h_c",
    "manipulability",
    "tau_pm",
    "tau_f",
    "tau",
    "integral",
)


def write_header(model, manifest: dict, path: Path) -> None:
    r, n = model.r, model.n
    nu = 6 * r
    nsi = max(nu - 6, 1)
    # self-checks of the reimplementation against the model
    rng = np.random.default_rng(0)
    for _ in range(3):
        re_, ra_ = random_rotation(rng), random_rotation(rng)
        got = psi(re_, ra_, model.system.s_e, model.system.s_i, r)
        assert np.allclose(got, np.array(model.Psi(re_, ra_)[0]), atol=1e-12)
    all_cases = cases(model)
    lines = [
        f"/* {path.name}: reference values of the hybrid law for {manifest['prefix']}, written by",
        " * runtime_c/tests/make_vectors.py from the Python model; do not edit. */",
        f"#ifndef MV_{manifest['prefix'].upper()}_VECTORS_H",
        f"#define MV_{manifest['prefix'].upper()}_VECTORS_H",
        f"#define MV_R {r}",
        f"#define MV_N {n}",
        f"#define MV_NU {nu}",
        f"#define MV_NSI {nsi}",
        f"#define MV_NCASES {len(all_cases)}",
        "typedef struct mv_case {",
        "  const char *name;",
        "  double kp[MV_NU], kd[MV_NU], kf[MV_NU], ki[MV_NU], kv[MV_NU];",
        "  int s_e[6], s_i[MV_NSI];",
        "  double R_e[9], dt, tau_max[MV_N], integral_max[MV_NU], manipulability_min, damping;",
        "  double integral0[MV_NU];",
        "  double theta[MV_N], dtheta[MV_N], f_h[MV_NU], z_d[MV_NU], u_d[MV_NU], du_d[MV_NU],"
        " h_d[MV_NU];",
        "  /* expected */",
        "  double z_c[MV_NU], R_a[9], u_c[MV_NU], h_c[MV_NU], manipulability[MV_R];",
        "  double tau_pm[MV_N], tau_f[MV_N], tau[MV_N], integral[MV_NU];",
        "  unsigned status;",
        "} mv_case;",
        "static const mv_case mv_cases[MV_NCASES] = {",
    ]
    for c in all_cases:
        ref = reference(model, c)
        f = [f'"{c["name"]}"']
        for k in ("kp", "kd", "kf", "ki", "kv"):
            f.append(_c_array(c[k]))
        f.append(_c_array(c["s_e"], lambda v: str(int(v))))
        f.append(_c_array(c["s_i"], lambda v: str(int(v))))
        f.append(_c_array(c["R_e"]))
        f.append(repr(float(c["dt"])))
        f.append(_c_array(c["tau_max"]))
        f.append(_c_array(c["integral_max"]))
        f.append(repr(float(c["manipulability_min"])))
        f.append(repr(float(c["damping"])))
        for k in ("integral0", "theta", "dtheta", "f_h", "z_d", "u_d", "du_d", "h_d"):
            f.append(_c_array(c[k]))
        for k in EXPECTED:
            f.append(_c_array(ref[k]))
        f.append(f"{ref['status']}u")
        lines.append("  {" + ",\n   ".join(f) + "},")
        print(
            f"make_vectors: {c['name']}: status {ref['status']}, manipulability "
            f"{np.round(ref['manipulability'], 4)}, |tau_p| {np.abs(ref['tau_p']).max():.3g}, "
            f"|tau_f| {np.abs(ref['tau_f']).max():.3g}, |tau_m| {np.abs(ref['tau_m']).max():.3g}",
            file=sys.stderr,
        )
    lines += ["};", "#endif", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    tmp.replace(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--generated", type=Path, default=ROOT / "generated" / "dual_puma560_rod")
    ap.add_argument("--system", default=None, help="system preset or TOML (default: manifest)")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    model, manifest = load_model(a.generated, a.system)
    write_header(model, manifest, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
