"""The C API of a generated model: one ``Spec`` (name, documented inputs and outputs, kernel)
per typed C function, built from the CasADi Functions of the symbolic model."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import casadi as ca

# =============================================================================================
# What is emitted: one spec per typed C function
# =============================================================================================


@dataclass
class Arg:
    name: str
    rows: int
    cols: int
    meaning: str

    @property
    def size(self) -> int:
        return self.rows * self.cols

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "shape": [self.rows, self.cols],
            "size": self.size,
            "storage": "column-major",
            "meaning": self.meaning,
        }


@dataclass
class Spec:
    """One typed C function ``<prefix>_<name>`` over the CasADi kernel ``kernel``."""

    name: str
    summary: str
    inputs: list[Arg]
    outputs: list[Arg]
    kernel: str  # CasADi Function name (without prefix) it calls
    group: str = "system"  # "system" or "arm<i>"
    arm: int | None = None
    sizes: dict = field(default_factory=dict)
    step_work: bool = False  # takes <prefix>_step_work (a function the C runtime calls)

    @property
    def work_type(self) -> str:
        """The suffix of the scratch struct it takes: ``step_work`` or ``work``."""
        return "step_work" if self.step_work else "work"

    def as_dict(self, prefix: str) -> dict:
        d = {
            "c_name": f"{prefix}_{self.name}",
            "group": self.group,
            "summary": self.summary,
            "inputs": [a.as_dict() for a in self.inputs],
            "outputs": [a.as_dict() for a in self.outputs],
            "kernel": f"{prefix}_{self.kernel}_casadi",
            "work": dict(self.sizes),
            "work_type": f"{prefix}_{self.work_type}",
        }
        if self.arm is not None:
            d["arm"] = self.arm
        return d


_THETA = "joint positions theta of all arms, arm 0 first (rad or m)"
_DTHETA = "joint velocities dtheta/dt, same order as theta"
_SIGMA = (
    "arbitrary joint acceleration projected into the null space of J (ignored for six-joint arms)"
)
_DAMPING = (
    "damping lambda of the per-arm damped least-squares inverse J_i^T (J_i J_i^T + lambda^2 I)^-1"
)
_F_H = (
    "wrist wrenches [force; moment] of each hand on the object, hand-frame axes, at the "
    "hand origin, arm 0 first"
)
_SDOT_A = "object acceleration [a_a; alpha_a] (world frame)"
_Z = "z = [p_a; log(R_a); p_b1 - p_a; log(R_b1 R_a^T); ...] over the first r-1 arms (world frame)"
_R_A = "object orientation R_a (one Karcher-mean step over the arms' estimates)"
_H = (
    "h = [f_e; f_r]: f_e = D_e^-1 (f_a - M_a sdot_a - N_a), the wrench of the object on "
    "the environment at O_e; f_r,i = f_bi - f_br (i < r)"
)
_TERMS_IN = (
    "the step terms output by measure at this step's theta and dtheta (their "
    "dynamics: the wrenches, sdot_a and payload given to measure do not enter them)"
)
_PAYLOAD = (
    "object inertial parameters [m, c_x, c_y, c_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]: "
    "mass (kg), centre of mass c from O_a in the object frame (m), inertia about the "
    "centre of mass in object-frame axes (kg m^2); PAYLOAD_DEFAULT is the description's"
)
_X_P = "motion-loop acceleration x_p (6r), e.g. Psi [K_p e_z + K_d e_u + du_d]"
_X_F = "force-loop term x_f (6r), e.g. Psi_bar [K_f e_h + K_i int e_h + K_v e_u + h_d]"

# name -> (summary, {argument name: meaning}); shapes come from the CasADi Functions.
SYSTEM_DOCS: dict[str, tuple[str, dict[str, str]]] = {
    "z": (
        "generalised position z = [p_a; phi_a; p_r] of the object and the internal position "
        "differences",
        {"theta": _THETA, "z": _Z, "R_a": _R_A, "p_a": "object centre O_a in the world frame"},
    ),
    "u": (
        "generalised velocity u = [s_a; s_r] = J(theta) dtheta",
        {"theta": _THETA, "dtheta": _DTHETA, "u": "u = [v_a; w_a; s_b1 - s_a; ...] (world frame)"},
    ),
    "J": (
        "multi-arm Jacobian J = U^T D_h^-T J_h (u = J dtheta)",
        {"theta": _THETA, "J": "J(theta)"},
    ),
    "Jdot_qdot": (
        "acceleration bias Jdot dtheta (du/dt = J theta_ddot + Jdot dtheta), "
        "including the rotation of the virtual sticks",
        {"theta": _THETA, "dtheta": _DTHETA, "Jdot_qdot": "Jdot(theta, dtheta) dtheta"},
    ),
    "Jpinv": (
        "right inverse J^+ of J (J^-1 for six-joint arms), built per arm",
        {"theta": _THETA, "Jpinv": "J^+(theta)"},
    ),
    "Jpinv_dls": (
        "damped least-squares inverse of J, built per arm",
        {
            "theta": _THETA,
            "damping": _DAMPING,
            "Jpinv": "J^+ with each J_i^+ replaced by J_i^T (J_i J_i^T + lambda^2 I)^-1",
        },
    ),
    "D_h": (
        "stick matrix D_h = blockdiag(D(l_hi)), D(l) = [I 0; -[l]x I]",
        {"theta": _THETA, "D_h": "D_h(theta); f_bi = D(l_hi) f_hi"},
    ),
    "D_e": (
        "contact stick matrix D_e = D(l_e), l_e from O_e to O_a",
        {"theta": _THETA, "D_e": "D_e(theta)"},
    ),
    "J_e": (
        "J_e = blockdiag(D_e, I_6(r-1)), which maps h to [f_a; f_r] terms of (6)",
        {"theta": _THETA, "J_e": "J_e(theta)"},
    ),
    "M_a": (
        "object inertia in generalised coordinates M'_a = blockdiag(M_a, 0) at O_a, "
        "M_a = [m I3, -m [rho]x; m [rho]x, I_c - m [rho]x^2], rho = R_a c, "
        "I_c = R_a I_body R_a^T",
        {"theta": _THETA, "payload": _PAYLOAD, "M_a": "M'_a(theta, payload)"},
    ),
    "N_a": (
        "object bias N'_a = [N_a; 0] at O_a, N_a = [m w x (w x rho) - m g; "
        "w x (I_O w) - m rho x g], I_O the lower right block of M_a",
        {
            "theta": _THETA,
            "dtheta": _DTHETA,
            "payload": _PAYLOAD,
            "N_a": "N'_a(theta, dtheta, payload)",
        },
    ),
    "H": (
        "system inertia H = D J^+ + J^T M'_a of equation (6), H du/dt + L = tau - J^T J_e h",
        {"theta": _THETA, "payload": _PAYLOAD, "H": "H(theta, payload)"},
    ),
    "L": (
        "system bias L = E - D J^+ Jdot dtheta + D (I - J^+ J) sigma + J^T N'_a of (6)",
        {
            "theta": _THETA,
            "dtheta": _DTHETA,
            "sigma": _SIGMA,
            "payload": _PAYLOAD,
            "L": "L(theta, dtheta, sigma, payload)",
        },
    ),
    "L_dls": (
        "system bias L with the damped least-squares inverse in place of J^+",
        {
            "theta": _THETA,
            "dtheta": _DTHETA,
            "sigma": _SIGMA,
            "damping": _DAMPING,
            "payload": _PAYLOAD,
            "L": "L(theta, dtheta, sigma, payload) with the damped inverse",
        },
    ),
    "sensor": (
        "wrist wrenches to the generalised force h = [f_e; f_r] and the resultant f_a",
        {
            "theta": _THETA,
            "dtheta": _DTHETA,
            "f_h": _F_H,
            "sdot_a": _SDOT_A,
            "payload": _PAYLOAD,
            "h": _H,
            "f_a": "resultant wrench of the hands on the object at O_a (world frame; "
            "independent of the payload)",
        },
    ),
    "Psi": (
        "selection matrices in the world frame, Psi = diag(A_e S_e A_e^T, A_a S_i A_a^T), "
        "Psi_bar = I - Psi",
        {
            "R_e": "contact-frame orientation R_e (world frame)",
            "R_a": "object orientation R_a (world frame)",
            "Psi": "Psi (position-controlled directions)",
            "Psi_bar": "I - Psi (force-controlled directions)",
        },
    ),
    "arm_terms": (
        "the per-arm terms of all arms, stacked, world frame",
        {
            "theta": _THETA,
            "dtheta": _DTHETA,
            "p_h": "hand origins O_hi",
            "J_h": "J_h = blockdiag(J_i), world-aligned [v; w] at O_hi",
            "Jdot_qdot_h": "[Jdot_i dtheta_i], world-aligned, stacked",
            "D": "D = blockdiag(D_i)",
            "E": "E = [E_1; ...; E_r]",
        },
    ),
    "control": (
        "the torques of the control law (7) without forming H, J or D: per arm one inverse "
        "dynamics at the commanded joint acceleration gives tau_pm = tau_p + tau_m = H x_p + L, "
        "and tau_f = J^T J_e x_f, from the step terms of measure (each arm's kinematics and "
        "the velocity part of its dynamics are computed once per step, in measure)",
        {
            "terms": _TERMS_IN,
            "sigma": _SIGMA,
            "x_p": _X_P,
            "x_f": _X_F,
            "payload": _PAYLOAD,
            "tau_pm": "H x_p + L(theta, dtheta, sigma)",
            "tau_f": "J^T J_e x_f",
        },
    ),
    "control_dls": (
        "control with the damped least-squares inverse in place of J^+",
        {
            "terms": _TERMS_IN,
            "sigma": _SIGMA,
            "x_p": _X_P,
            "x_f": _X_F,
            "damping": _DAMPING,
            "payload": _PAYLOAD,
            "tau_pm": "H x_p + L (damped inverse)",
            "tau_f": "J^T J_e x_f",
        },
    ),
    "velocity": (
        "joint velocities J^+ u from the step terms, arm by arm (Jpinv u without forming J^+: "
        "the runtime's friction compensation at u_d)",
        {
            "terms": _TERMS_IN,
            "u": "generalised velocity u = [s_a; s_r] (e.g. the reference u_d)",
            "dtheta": "J^+ u at the state of the terms",
        },
    ),
    "velocity_dls": (
        "velocity with the damped least-squares inverse (Jpinv_dls u)",
        {
            "terms": _TERMS_IN,
            "u": "generalised velocity u = [s_a; s_r] (e.g. the reference u_d)",
            "damping": _DAMPING,
            "dtheta": "J^+ u, each J_i^+ replaced by J_i^T (J_i J_i^T + lambda^2 I)^-1",
        },
    ),
    "measure": (
        "what a controller measures in one pass: z, R_a, u, h and each arm's "
        "manipulability, and the step terms for control",
        {
            "theta": _THETA,
            "dtheta": _DTHETA,
            "f_h": _F_H,
            "sdot_a": _SDOT_A,
            "payload": _PAYLOAD,
            "z": _Z,
            "R_a": _R_A,
            "u": "u = J dtheta",
            "h": _H,
            "w": "manipulability sqrt(det(J_i J_i^T)) of each arm",
            "terms": "the step terms at (theta, dtheta): each arm's Jacobian, sticks, hand "
            "rotation, tip bias, joint sines and cosines and the velocity part of its inverse "
            "dynamics, then the object's R_a, angular velocity and contact stick (not the "
            "payload); an opaque input of control and control_dls",
        },
    ),
    "couple": (
        "split step (one board per arm), object level: z, R_a, u, h and the object's step terms "
        "from every arm's arm<i>_measure outputs (means, differences, the sensor map's object "
        "part; the same numbers as measure)",
        {
            "p_b": "each arm's stick tip p_bi (column i = arm i's p_b of arm<i>_measure)",
            "R_b": "each arm's object orientation R_bi, column i = vec(R_bi) (column-major)",
            "s_b": "each arm's tip twist s_bi (column i)",
            "f_b": "each arm's hand wrench at the stick tip f_bi, world axes (column i)",
            "sdot_a": _SDOT_A,
            "payload": _PAYLOAD,
            "z": _Z,
            "R_a": _R_A,
            "u": "u = J dtheta",
            "h": _H,
            "object": "the object's step terms [vec(R_a); w_a; l_e], input of couple_control",
        },
    ),
    "couple_control": (
        "split step, object level: what each arm's arm<i>_torque needs from the law's object "
        "space, w_p,i = (U^-T x_p)_i, y_f,i = (U J_e x_f)_i, m_x = M_a x_p,a / r, n_r = N_a / r",
        {
            "object": "the object's step terms output by couple",
            "x_p": _X_P,
            "x_f": _X_F,
            "payload": _PAYLOAD,
            "w_p": "w_p,i of each arm, arm 0 first (6 each)",
            "y_f": "y_f,i of each arm, arm 0 first (6 each)",
            "m_x": "M_a x_p,a / r (shared by every arm)",
            "n_r": "N_a / r (shared by every arm)",
        },
    ),
}

ARM_KERNELS = (
    "fk",
    "jacobian",
    "Jdot_qdot",
    "mass_matrix",
    "bias",
    "bundle",
    "inverse_dynamics",
)

API_VERSION = 12
"""Version of the generated C API and of the runtime built on it (``MULTIARM_RUNTIME_API_VERSION``
of runtime_c/include/multiarm_runtime.h): bumped whenever a prototype, the meaning of an
argument, the work struct or a struct of the runtime changes. 1: multiarm 0.1.0 (``control``
took theta and dtheta); 2: ``control`` takes measure's step terms, per-arm
``arm<k>_Jdot_qdot`` (was ``arm<k>_jdot_qdot``);
3: the object's inertial parameters are a run-time input ``payload[<PREFIX>_NPAYLOAD]`` (last
input of M_a, N_a, H, L, L_dls, sensor, measure, control, control_dls; the header's
``<PREFIX>_PAYLOAD_DEFAULT`` is the description's), the object's centre of mass may be offset
from O_a, and the step terms' object part is [vec(R_a); w_a; l_e] (NTERMS 3 smaller);
4: the header defines ``<PREFIX>_JJT_NORM_MAX`` (the runtime's smallest damping follows from
it) and the runtime's controller struct has the null-space posture parameters ``ns_kp``,
``ns_kd`` and ``ns_home`` (the generated prototypes are those of 3);
5: the split step (one board per arm): ``couple``, ``couple_control`` and per arm
``arm<k>_measure``, ``arm<k>_torque``, ``arm<k>_torque_dls``, the header's split tables
(``<PREFIX>_NTERMS_ARM<k>``, ``_ARM_MEASURES``, ...) and the runtime's ``board`` mode;
6: the step as per-arm inverse dynamics: ``control``, ``control_dls``, ``arm<k>_torque`` and
``arm<k>_torque_dls`` return ``tau_pm`` = tau_p + tau_m and ``tau_f`` (no separate tau_p,
tau_m), the step terms hold no D_i or E_i (``<PREFIX>_NTERMS`` changed), per arm
``arm<k>_inverse_dynamics`` (q, qd, qdd) and ``arm<k>_rnea`` (from the step terms; the
runtime's disturbance observer, table ``<PREFIX>_ARM_RNEAS``, in place of ``ARM_BUNDLES``), and
the runtime's outputs carry ``tau_pm`` in place of ``tau_p`` and ``tau_m``;
7: the runtime's friction compensation and identification (controller fields ``fr_*``,
``fid_*`` and ``dob_fr_sent``, output ``tau_fr``, ``friction_estimate``, ``ctrl_friction_*``;
the generated prototypes are those of 6);
8: the runtime's parameters are validated when committed, not every step
(``<prefix>_ctrl_commit``, ``<prefix>_ctrl_set_contact_frame``, the struct
``<prefix>_ctrl_params`` and the controller's committed copy ``active`` and ``committed``;
``ctrl_init`` commits nothing; the generated prototypes are those of 7);
9: ``velocity`` and ``velocity_dls`` (J⁺ u from the step terms, the runtime's friction
compensation, which called Jpinv and Jpinv_dls) are new; the functions the runtime calls
(``STEP_WORK_FUNCTIONS``, every ``arm<k>_measure``, ``_torque``, ``_torque_dls`` and ``_rnea``)
take ``<prefix>_step_work``, sized for them
(``<PREFIX>_SZ_ARG_STEP``, ``_SZ_RES_STEP``, ``_SZ_IW_STEP``, ``_SZ_W_STEP``), the
controller's scratch; every other function keeps ``<prefix>_work``; the runtime's header
types the per-arm tables' entries (``<prefix>_arm_measure_fn`` ...);
10: the runtime's controller holds one copy of the parameters, the committed one, and what
lasts between steps only: the caller owns its ``<prefix>_ctrl_params`` (``ctrl_defaults``,
``ctrl_params_get``; ``ctrl_commit(c, &p)``, ``ctrl_validate(&p)``), the scratch
``<prefix>_ctrl_scratch`` (the step terms and the step work, named to ``ctrl_init(c, &s)`` and
``board_init(b, arm, &s)``) and the calibrations' sums (``<prefix>_tare_sums``,
``_payload_sums``, ``_friction_sums``, named to each ``*_begin``); the generated prototypes are
those of 9;
11: the runtime's parameters have ``ff_force_dirs`` (the reference acceleration in the
force-controlled directions, after ``s_i``); the generated prototypes are those of 10;
12: the runtime's parameters have ``u_lag`` (the measured velocity's lag e_u allows for,
after ``dt``); the generated prototypes are those of 11.
Emitted as ``<PREFIX>_API_VERSION`` and in manifest.json; the C runtime refuses to compile
against another version and the Python bindings refuse to load one.
``tests/test_codegen.py::test_api_version_tracks_the_prototypes`` fails when the prototypes
change without a new version in ``API_PROTOTYPES``."""

API_PROTOTYPES = {
    2: "5742a78578e33ed5015dad01730c6447e2a37de54724cfacdc7127568dac9b72",
    3: "67b557e76d0ddf0ff0ad2b5305ff9e6ddda26680085f0155074cdd9c94764e08",
    4: "67b557e76d0ddf0ff0ad2b5305ff9e6ddda26680085f0155074cdd9c94764e08",
    5: "64908e47021bc57e190459e461d9f8c49c761412dcad4c3a8e73dc53a4379ee9",
    6: "18db0f69d9ea4faaa4f8e26d3c8ec77399aa5bc7fba7a3b52a306e190a897913",
    7: "18db0f69d9ea4faaa4f8e26d3c8ec77399aa5bc7fba7a3b52a306e190a897913",
    8: "18db0f69d9ea4faaa4f8e26d3c8ec77399aa5bc7fba7a3b52a306e190a897913",
    9: "87741b1997f6a78f9bb01802280dd34bdfca66f74fb1a52de7a2301500751d07",
    10: "87741b1997f6a78f9bb01802280dd34bdfca66f74fb1a52de7a2301500751d07",
    11: "87741b1997f6a78f9bb01802280dd34bdfca66f74fb1a52de7a2301500751d07",
    12: "87741b1997f6a78f9bb01802280dd34bdfca66f74fb1a52de7a2301500751d07",
}
"""``prototype_digest`` of the preset ``dual_puma560_rod`` at each API version (from 2 on)."""


def prototype_digest(functions: list[dict], prefix: str) -> str:
    """SHA-256 of what a caller's code depends on: each function's name, and its inputs' and
    outputs' names and shapes, in order (manifest.json's "functions", prefix taken out), and
    from version 8 on the scratch struct it takes where that is ``<prefix>_step_work``;
    documentation text and work sizes are left out."""
    rows = [
        [
            f["c_name"].removeprefix(prefix + "_"),
            [[a["name"], a["shape"]] for a in f["inputs"]],
            [[a["name"], a["shape"]] for a in f["outputs"]],
        ]
        + (
            [f["work_type"].removeprefix(prefix + "_")]
            if f.get("work_type", "").endswith("_step_work")
            else []
        )
        for f in functions
    ]
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


def _arm_docs(i: int) -> dict[str, tuple[str, dict[str, str]]]:
    frame = f"arm {i}'s base frame"
    m = {
        "q": f"joint positions of arm {i} (rad or m)",
        "qd": f"joint velocities of arm {i}",
        "T": f"hand pose, homogeneous 4x4, in {frame}",
        "J": f"geometric Jacobian J_i of the hand origin, [v; w] in {frame} axes",
        "Jdot_qdot": "Jdot_i qd: classical acceleration [a; alpha] of the hand origin at zero "
        f"joint acceleration, {frame} axes",
        "D": "joint-space inertia D_i (with rotor inertia)",
        "E": "E_i: Coriolis, centrifugal and gravity torques (the system's gravity seen in "
        f"{frame})",
        "qdd": f"joint accelerations of arm {i}",
        "tau": "D_i qdd + E_i: the joint torques that give the arm the acceleration qdd",
    }
    summaries = {
        "fk": "hand pose",
        "jacobian": "hand Jacobian J_i",
        "Jdot_qdot": "acceleration bias Jdot_i qd",
        "mass_matrix": "inertia D_i",
        "bias": "bias torques E_i",
        "bundle": "hand pose, J_i, Jdot_i qd, D_i and E_i in one pass",
        "inverse_dynamics": "inverse dynamics D_i qdd + E_i by recursive Newton-Euler",
    }
    return {k: (f"arm {i}: {summaries[k]} (base frame)", m) for k in ARM_KERNELS}


SPLIT_KERNELS = ("measure", "torque", "torque_dls", "rnea")
"""The per-arm entry points of the split step (one board per arm), ``arm<i>_<kernel>``."""

STEP_WORK_FUNCTIONS = tuple(
    "z sensor control control_dls velocity velocity_dls measure couple couple_control".split()
)
"""The system functions the C runtime calls (ctrl_step: measure, control, control_dls and the
friction compensation's velocity, velocity_dls; the payload identification: sensor, z; the
split step: couple, couple_control): with every arm's ``SPLIT_KERNELS`` they take
``<prefix>_step_work``, sized for them alone (``<PREFIX>_SZ_*_STEP``), the scratch the runtime's
controller holds; every other function takes ``<prefix>_work`` (``<PREFIX>_SZ_*``, the maxima
over all functions)."""


def _split_docs(i: int) -> dict[str, tuple[str, dict[str, str]]]:
    torque = {
        "terms": f"arm {i}'s step terms, output by arm{i}_measure at this step",
        "sigma": f"arm {i}'s null-space joint acceleration (ignored for a six-joint arm)",
        "w_p": f"w_p,{i} of couple_control (6)",
        "y_f": f"y_f,{i} of couple_control (6)",
        "m_x": "m_x of couple_control",
        "n_r": "n_r of couple_control",
        "damping": _DAMPING,
        "tau_pm": f"arm {i}'s rows of H x_p + L",
        "tau_f": f"arm {i}'s rows of J^T J_e x_f",
    }
    rnea = {
        "terms": f"arm {i}'s step terms, output by arm{i}_measure (or measure) at this step",
        "qdd": f"joint accelerations of arm {i}",
        "f_h": f"arm {i}'s hand wrench on what it holds [force; moment], hand-frame axes, at the "
        "hand origin",
        "tau": f"D_{i} qdd + E_{i} + J_{i}^T R_h{i} f_h at the state of the terms",
    }
    measure = {
        "q": f"joint positions of arm {i}",
        "qd": f"joint velocities of arm {i}",
        "f_h": f"arm {i}'s wrist wrench [force; moment], hand-frame axes, at the hand origin",
        "p_b": f"stick tip p_b{i} (world frame), arm {i}'s estimate of O_a",
        "R_b": f"object orientation R_b{i} seen through arm {i}",
        "s_b": f"tip twist s_b{i}",
        "f_b": f"the hand's wrench at the stick tip, f_b{i} = D(l_h{i}) R_h{i} f_h (world axes)",
        "w": f"arm {i}'s manipulability",
        "terms": f"arm {i}'s step terms (Jacobian, sticks, hand rotation, tip bias, the first "
        f"half of its inverse dynamics): input of arm{i}_torque and arm{i}_rnea",
    }
    return {
        "measure": (
            f"split step, arm {i}: what the object-level couple needs from this arm, and the "
            "arm's step terms",
            measure,
        ),
        "torque": (f"split step, arm {i}: its torques of law (7)", torque),
        "torque_dls": (
            f"split step, arm {i}: its torques with the damped least-squares inverse",
            torque,
        ),
        "rnea": (
            f"arm {i}: inverse dynamics from its step terms (the runtime's disturbance observer)",
            rnea,
        ),
    }


C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while work".split()
)


def _c_name(name: str) -> str:
    """An argument name usable as a C parameter beside ``work``."""
    if not (name.isascii() and name.isidentifier()):
        raise ValueError(f"argument name {name!r} is not a C identifier")
    return name + "_" if name in C_KEYWORDS else name


def _spec_from_function(
    name: str,
    f: ca.Function,
    docs: tuple[str, dict[str, str]] | None,
    kernel: str,
    group: str = "system",
    arm: int | None = None,
) -> Spec:
    summary, meanings = docs or (f"see SymbolicSystem.{name} in generator/symbolic_system.py", {})

    def args(names, shape):
        return [
            Arg(_c_name(nm), *shape(k), meanings.get(nm, f"{nm} of the CasADi Function {name}"))
            for k, nm in enumerate(names)
        ]

    return Spec(
        name,
        summary,
        args(f.name_in(), f.size_in),
        args(f.name_out(), f.size_out),
        kernel,
        group,
        arm,
    )


def build_specs(model, funcs: dict[str, ca.Function]) -> list[Spec]:
    """The typed C functions: every system Function, then per arm its base-frame Functions
    (calling the kernel of its type)."""
    specs = [
        _spec_from_function(name, funcs[name], SYSTEM_DOCS.get(name), name)
        for name in model.FUNCTIONS
    ]
    for s in specs:
        s.step_work = s.name in STEP_WORK_FUNCTIONS
    for i, at in enumerate(model.arm_type):
        docs = _arm_docs(i)
        for k in ARM_KERNELS:
            specs.append(
                _spec_from_function(
                    f"arm{i}_{k}",
                    funcs[f"{at.name}_{k}"],
                    docs[k],
                    f"{at.name}_{k}",
                    group=f"arm{i}",
                    arm=i,
                )
            )
        split = _split_docs(i)
        for k in SPLIT_KERNELS:
            name = f"arm{i}_{k}"
            specs.append(
                _spec_from_function(name, funcs[name], split[k], name, group=f"arm{i}", arm=i)
            )
            specs[-1].step_work = True
    return specs
