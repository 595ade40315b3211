"""Python binding to the C control runtime (runtime_c/, issue 5) compiled with a generated folder.

``Controller(dir)`` compiles the runtime's sources (``runtime_c/src/*.c``) together with the
folder's generated sources (gcc ``-std=c99 -O2 -shared -fPIC``, MULTIARM_PREFIX /
MULTIARM_PREFIX_UPPER / MULTIARM_MODEL_HEADER from its manifest.json) into the same cache as
``generator.codegen.binding`` (``<build cache>/<hash>``; the hash covers the sources, the
runtime's headers and the flags; the runtime's files and the default folder come from
``generator.resources``) and mirrors the C structs with ctypes; a small layout probe compiled in
with the runtime checks sizes and offsets against the C compiler's, so a drift between this file
and multiarm_runtime.h fails loudly instead of corrupting memory.

    ctrl = Controller("generated/dual_puma560_rod")     # ctrl_init, ctrl_commit: defaults
    ctrl.kp[:] = 100.0                                   # parameters are numpy views of the C
    struct
    ctrl.s_e[2] = 0; ctrl.R_e[:] = R                     # R_e as a 3x3 view (column-major in C)
    ctrl.dt = 0.007
    assert ctrl.commit() == OK                           # or ctrl.check() (raises)
    out = ctrl.step(theta, dtheta, f_h, z_d, u_d, du_d, h_d)
    ctrl.set_contact_frame(R2)                           # R_e alone, checked and committed
    out["tau"], out["tau_pm"], out["h_c"], out["status"], flag_names(out["status"])

The step runs the committed parameters (multiarm_runtime.h "Parameters"): the fields are the
binding's own <prefix>_ctrl_params (C API 10: the caller's, not the controller's), written since
the last ``commit()`` / ``check()`` they are not seen by C, so ``step`` raises on a committed
controller whose fields differ from its committed copy (``pending()``) rather than run what the
caller did not mean; ``validate()`` checks the fields without committing them. What C commits
by itself (a calibration's result, the contact frame) the binding copies back into the fields.
The object also owns the controller's scratch and the calibrations' sums (C API 10,
multiarm_runtime.h "Memory").

``step`` returns a dict of copies: tau, tau_pm (= tau_p + tau_m = H x_p + L), tau_f (n), z_c,
u_c, h_c, f_h (6r: the wrist wrenches the sensor map used, raw - bias, low-pass filtered), R_a
(3x3), manipulability (r), status, fault, rc and flags (the names of the status bits). The state
(integral, saturated_last, fault, status, f_h_filtered, filter_primed, tare_mean, tare_count,
tare_active) is visible and writable the same way. The wrist-sensor parameters f_h_bias and
f_h_cutoff (Hz, 0 = unfiltered) are fields like the gains; ``tare_begin / tare_add / tare_end``
(or ``tare`` over an array of samples) measure f_h_bias. The object's inertial parameters are
the field ``payload`` (10: m, c in the object frame, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz about
the centre of mass; init: the description's); ``payload_begin / payload_add / payload_end`` (or
``identify_payload`` over (theta, f_h) samples at rest) estimate m and c and write them into it:

    ctrl.tare(f_h_free)                                  # hands free: the sensors' bias
    est = ctrl.identify_payload([(theta_k, f_h_k) for k in poses])
    est["rc"], est["mass"], est["com"], est["condition"], est["rank"], ctrl.payload

The null-space posture term of redundant arms (off after init; multiarm_runtime.h) is the fields
``ns_kp``, ``ns_kd`` (n each, 1/s² and 1/s) and ``ns_home`` (n, the posture):

    ctrl.ns_home = home; ctrl.ns_kp = 25.0; ctrl.ns_kd = 10.0; ctrl.check()

The friction compensation (C API 7) is the fields ``fr_viscous``, ``fr_coulomb_pos``,
``fr_coulomb_neg`` (n each) and ``fr_width``; ``friction_begin(speed_min)``, then ``step`` during
a calibration motion (or ``friction_add(v, tau_friction)`` with recorded samples), then
``friction_end()`` identify them (``step``'s outputs carry ``tau_fr``):

    ctrl.friction_begin(0.1); [ctrl.step(...) for each sample]; est = ctrl.friction_end()
    est["rc"], est["accepted"], est["coulomb_pos"], est["viscous"], ctrl.fr_coulomb_pos

Joint torque sensing (off after init) is the fields ``jts_gain`` (K_T, 0 … ``JTS_GAIN_MAX``),
``jts_cutoff`` (Hz) and ``jts_armature`` (n, the rotor inertia the model includes); ``step``
takes the link-side joint torques as ``tau_s`` and its outputs carry ``tau_jts``:

    ctrl.jts_gain = 1.0; ctrl.jts_cutoff = 50.0; ctrl.jts_armature = A; ctrl.check()
    out = ctrl.step(theta, dtheta, f_h, z_d, u_d, du_d, h_d, tau_s=tau_s); out["tau_jts"]

A Controller owns its C struct (with the generated kernels' scratch), so it is not
re-entrant: one per thread. Wrist wrenches f_h are hand-on-object, hand-frame axes (see
multiarm_runtime.h).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..resources import build_cache, generated_dir, runtime_dir, runtime_files, runtime_sources
from .binding import compile_failure, load, read_manifest

RUNTIME_DIR = runtime_dir()
DEFAULT_GENERATED = generated_dir()
CFLAGS = ("-std=c99", "-O2", "-shared", "-fPIC")

# ---- the constants of multiarm_runtime.h -----------------------------------------------------
(
    OK,
    ERR_NULL,
    ERR_GAIN,
    ERR_PERIOD,
    ERR_LIMIT,
    ERR_SELECTION,
    ERR_FRAME,
    ERR_SINGULAR,
    FAULT,
    ERR_FILTER,
    ERR_BIAS,
    ERR_TARE,
    ERR_PAYLOAD,
    ERR_IDENT,
    ERR_OBSERVER,
    ERR_ARM,
    ERR_FRICTION,
    ERR_JTS,
    ERR_POSE_INTEGRAL,
) = range(19)
CODE_NAMES = {
    OK: "OK",
    ERR_NULL: "ERR_NULL",
    ERR_GAIN: "ERR_GAIN",
    ERR_PERIOD: "ERR_PERIOD",
    ERR_LIMIT: "ERR_LIMIT",
    ERR_SELECTION: "ERR_SELECTION",
    ERR_FRAME: "ERR_FRAME",
    ERR_SINGULAR: "ERR_SINGULAR",
    FAULT: "FAULT",
    ERR_FILTER: "ERR_FILTER",
    ERR_BIAS: "ERR_BIAS",
    ERR_TARE: "ERR_TARE",
    ERR_PAYLOAD: "ERR_PAYLOAD",
    ERR_IDENT: "ERR_IDENT",
    ERR_OBSERVER: "ERR_OBSERVER",
    ERR_ARM: "ERR_ARM",
    ERR_FRICTION: "ERR_FRICTION",
    ERR_JTS: "ERR_JTS",
    ERR_POSE_INTEGRAL: "ERR_POSE_INTEGRAL",
}
JTS_GAIN_MAX = 1.0
"""MA_JTS_GAIN_MAX of multiarm_runtime.h (the joint torque loop's largest gain)."""
PAYLOAD_COND_MAX = 1e3
"""MA_PAYLOAD_COND_MAX of multiarm_runtime.h."""
SATURATED, DAMPED, INTEGRAL_CLAMPED, INTEGRAL_FROZEN, HOLD, ZERO = (1 << k for k in range(6))
FLAG_NAMES = {
    SATURATED: "SATURATED",
    DAMPED: "DAMPED",
    INTEGRAL_CLAMPED: "INTEGRAL_CLAMPED",
    INTEGRAL_FROZEN: "INTEGRAL_FROZEN",
    HOLD: "HOLD",
    ZERO: "ZERO",
}
FAULT_NONE, FAULT_STATE, FAULT_SENSOR, FAULT_REFERENCE, FAULT_NUMERIC, FAULT_PARAMS = range(6)
FAULT_PEER, FAULT_LINK = 6, 7  # split mode (board_*): another board's fault, a message lost
FAULT_NAMES = {
    FAULT_NONE: "NONE",
    FAULT_STATE: "STATE",
    FAULT_SENSOR: "SENSOR",
    FAULT_REFERENCE: "REFERENCE",
    FAULT_NUMERIC: "NUMERIC",
    FAULT_PARAMS: "PARAMS",
    FAULT_PEER: "PEER",
    FAULT_LINK: "LINK",
}


def flag_names(status: int) -> list[str]:
    """Names of the status bits set in ``status``."""
    return [name for bit, name in FLAG_NAMES.items() if status & bit]


# Layout probe compiled with the runtime: sizes and offsets as the C compiler lays them out, one
# case per row of _PROBE_FIELDS (the probe's number, the binding's struct name, the member or
# None for the size).
_PROBE_FIELDS = [
    (0, "controller", None),
    (1, "input", None),
    (2, "output", None),
    (3, "params", "s_e"),
    (4, "params", "R_e"),
    (5, "params", "hold_damping"),
    (6, "controller", "integral"),
    (7, "controller", "status"),
    (8, "scratch", "work"),
    (9, "output", "manipulability"),
    (10, "output", "fault"),
    (11, "params", "f_h_bias"),
    (12, "controller", "f_h_filtered"),
    (13, "controller", "tare"),
    (14, "output", "f_h"),
    (15, "params", "payload"),
    (16, "payload_sums", "ata"),
    (17, "controller", "ident"),
    (18, "estimate", None),
    (19, "estimate", "condition"),
    (20, "estimate", "residual_moment"),
    (21, "controller", "dob_steps"),
    (22, "output", "tau_d"),
    (23, "params", "ns_kp"),
    (24, "params", "ns_home"),
    (25, "params", "fr_width"),
    (26, "controller", "fid"),
    (27, "output", "tau_fr"),
    (28, "friction", None),
    (29, "friction", "joint"),
    (30, "controller", "dob_fr_sent"),
    (31, "controller", "active"),
    (32, "controller", "committed"),
    (33, "params", None),
    (34, "params", "jts_armature"),
    (35, "controller", "jts_sent"),
    (36, "input", "tau_s"),
    (37, "output", "tau_jts"),
    (38, "scratch", None),
    (39, "tare_sums", None),
    (40, "payload_sums", None),
    (41, "friction_sums", None),
    (42, "friction_sums", "speed_min"),
    (43, "controller", "scratch"),
    (44, "payload_sums", "count"),
    (45, "tare_sums", "count"),
    (46, "params", "ff_force_dirs"),
    (47, "params", "u_lag"),
]
_PROBE_STRUCTS = {
    "controller": "controller",
    "input": "ctrl_input",
    "output": "ctrl_output",
    "params": "ctrl_params",
    "estimate": "payload_estimate",
    "friction": "friction_estimate",
    "scratch": "ctrl_scratch",
    "tare_sums": "tare_sums",
    "payload_sums": "payload_sums",
    "friction_sums": "friction_sums",
}
_PROBE = (
    '#include "multiarm_runtime.h"\n#include <stddef.h>\n'
    "size_t MA(ctrl_layout_probe)(int what);\n"
    "size_t MA(ctrl_layout_probe)(int what) {\n  switch (what) {\n"
    + "".join(
        f"    case {i}: return "
        + (
            f"sizeof(MA({_PROBE_STRUCTS[st]}));\n"
            if field is None
            else f"offsetof(MA({_PROBE_STRUCTS[st]}), {field});\n"
        )
        for i, st, field in _PROBE_FIELDS
    )
    + "    default: return 0;\n  }\n}\n"
)


def build(
    directory: str | Path = DEFAULT_GENERATED,
    precision: str | None = None,
    cc: str = "gcc",
    extra_flags: tuple[str, ...] = (),
) -> Path:
    """Compile the runtime with a generated folder into a shared library (cached); its path."""
    directory = Path(directory).resolve()
    manifest = read_manifest(directory)
    precision = precision or manifest["precision"]
    if precision not in ("double", "float"):
        raise ValueError(f"precision must be 'double' or 'float', got {precision!r}")
    prefix = manifest["prefix"]
    files = manifest["files"]
    flags = (
        list(CFLAGS)
        + [
            f"-D{manifest['precision_macro']}={1 if precision == 'float' else 0}",
            f"-DMULTIARM_PREFIX={prefix}",
            f"-DMULTIARM_PREFIX_UPPER={prefix.upper()}",
            f'-DMULTIARM_MODEL_HEADER="{files["header"]}"',
            f"-I{directory}",
            f"-I{RUNTIME_DIR / 'include'}",
        ]
        + list(extra_flags)
    )
    sources = [directory / s for s in files["sources"]] + runtime_sources(RUNTIME_DIR)
    headers = [directory / files["header"]] + [
        RUNTIME_DIR / rel for rel in runtime_files(RUNTIME_DIR) if rel.endswith(".h")
    ]
    h = hashlib.sha256()
    h.update(json.dumps(["runtime", cc, [f for f in flags if not f.startswith("-I")]]).encode())
    for s in headers + sources:
        h.update(s.name.encode() + b"\0" + s.read_bytes() + b"\0")
    h.update(_PROBE.encode())
    out_dir = build_cache() / h.hexdigest()[:24]
    lib = out_dir / f"lib{prefix}_runtime.so"
    if lib.is_file():
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    probe = out_dir / "layout_probe.c"
    probe.write_text(_PROBE, encoding="utf-8")
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=out_dir)
    os.close(fd)
    cmd = [cc, *flags, *[str(s) for s in sources], str(probe), "-o", tmp, "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise compile_failure(f"the runtime with {directory}", cmd, proc.stderr, out_dir)
        os.replace(tmp, lib)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


DOB_HISTORY = 8
"""MA_DOB_HISTORY of multiarm_runtime.h (torques the disturbance observer remembers)."""


def _structs(manifest: dict, real):
    """ctypes mirrors of <prefix>_ctrl_params (the caller's parameters and the controller's
    committed copy ``active``), _controller, _ctrl_scratch (with <prefix>_step_work), _ctrl_input,
    _ctrl_output, _payload_estimate, _friction_estimate and the calibrations' sums (_tare_sums,
    _payload_sums, _friction_sums), as a dict by the probe's names.

    Long because the ctypes mirrors must list the C structs' fields in declaration order; one place
    keeps them next to each other."""
    r, n = manifest["r"], manifest["n"]
    npayload = len(manifest["payload_default"])
    nu = 6 * r
    w = manifest["work_step"]  # the controller's scratch: <prefix>_step_work

    class Work(ctypes.Structure):
        _fields_ = [
            ("arg", ctypes.c_void_p * w["sz_arg"]),
            ("res", ctypes.c_void_p * w["sz_res"]),
            ("iw", ctypes.c_int * max(1, w["sz_iw"])),
            ("w", real * max(1, w["sz_w"])),
        ]

    params = [
        ("kp", real * nu),
        ("kd", real * nu),
        ("kf", real * nu),
        ("ki", real * nu),
        ("kv", real * nu),
        ("s_e", ctypes.c_int * 6),
        ("s_i", ctypes.c_int * max(nu - 6, 1)),
        ("ff_force_dirs", ctypes.c_int),
        ("R_e", real * 9),
        ("dt", real),
        ("u_lag", real),
        ("tau_max", real * n),
        ("integral_max", real * nu),
        ("ki_z", real * nu),
        ("z_integral_max", real * nu),
        ("manipulability_min", real),
        ("damping", real),
        ("q_min", real * n),
        ("q_max", real * n),
        ("qd_max", real * n),
        ("f_max", real),
        ("ref_max", real),
        ("hold_damping", real),
        ("f_h_bias", real * nu),
        ("f_h_cutoff", real * nu),
        ("dob_cutoff", real),
        ("dob_delay", ctypes.c_int),
        ("dob_max", real * n),
        ("payload", real * npayload),
        ("ns_kp", real * n),
        ("ns_kd", real * n),
        ("ns_home", real * n),
        ("fr_viscous", real * n),
        ("fr_coulomb_pos", real * n),
        ("fr_coulomb_neg", real * n),
        ("fr_width", real),
        ("jts_gain", real),
        ("jts_cutoff", real),
        ("jts_armature", real * n),
    ]

    class ParamsStruct(ctypes.Structure):  # <prefix>_ctrl_params
        _fields_ = params

    class TareSums(ctypes.Structure):
        _fields_ = [("mean", real * nu), ("count", ctypes.c_int)]

    class PayloadSums(ctypes.Structure):
        _fields_ = [
            ("ata", real * 16),
            ("atb", real * 4),
            ("btb", real * 2),
            ("count", ctypes.c_int),
        ]

    class FrictionSums(ctypes.Structure):
        _fields_ = [
            ("ata", real * (6 * n)),
            ("atb", real * (3 * n)),
            ("yty", real * n),
            ("pos", ctypes.c_int * n),
            ("neg", ctypes.c_int * n),
            ("vmax", real * n),
            ("speed_min", real),
            ("win_phi", real * (2 * n)),
            ("win_y", real * n),
            ("win_count", ctypes.c_int),
            ("win_len", ctypes.c_int),
        ]

    class Scratch(ctypes.Structure):
        _fields_ = [("terms", real * manifest["terms"]), ("work", Work)]

    class ControllerStruct(ctypes.Structure):
        _fields_ = [
            ("active", ParamsStruct),
            ("committed", ctypes.c_uint),
            ("integral", real * nu),
            ("z_integral", real * nu),
            ("z_integral_on", ctypes.c_int),
            ("friction_on", ctypes.c_int),
            ("posture_on", ctypes.c_int),
            ("f_h_alpha", real * nu),
            ("dob_alpha", real),
            ("jts_alpha", real),
            ("saturated_last", ctypes.c_int),
            ("fault", ctypes.c_int),
            ("status", ctypes.c_uint),
            ("f_h_filtered", real * nu),
            ("filter_primed", ctypes.c_int),
            ("dob_estimate", real * n),
            ("dob_dtheta_prev", real * n),
            ("dob_f_prev", real * nu),
            ("dob_tau_sent", real * (DOB_HISTORY * n)),
            ("dob_fr_sent", real * (DOB_HISTORY * n)),
            ("fr_dtheta_d_prev", real * n),
            ("dob_steps", ctypes.c_int),
            ("dob_head", ctypes.c_int),
            ("jts_estimate", real * n),
            ("jts_sent", real * (DOB_HISTORY * n)),
            ("tare", ctypes.c_void_p),
            ("ident", ctypes.c_void_p),
            ("fid", ctypes.c_void_p),
            ("scratch", ctypes.c_void_p),
        ]

    class InputStruct(ctypes.Structure):
        _fields_ = [
            ("theta", real * n),
            ("dtheta", real * n),
            ("f_h", real * nu),
            ("z_d", real * nu),
            ("u_d", real * nu),
            ("du_d", real * nu),
            ("h_d", real * nu),
            ("tau_s", real * n),
        ]

    class OutputStruct(ctypes.Structure):
        _fields_ = [
            ("tau", real * n),
            ("tau_pm", real * n),
            ("tau_f", real * n),
            ("z_c", real * nu),
            ("u_c", real * nu),
            ("h_c", real * nu),
            ("R_a", real * 9),
            ("f_h", real * nu),
            ("tau_d", real * n),
            ("tau_fr", real * n),
            ("tau_jts", real * n),
            ("manipulability", real * r),
            ("status", ctypes.c_uint),
            ("fault", ctypes.c_int),
        ]

    class EstimateStruct(ctypes.Structure):
        _fields_ = [
            ("mass", real),
            ("com", real * 3),
            ("condition", real),
            ("rank", ctypes.c_int),
            ("samples", ctypes.c_int),
            ("residual_force", real),
            ("residual_moment", real),
        ]

    class FrictionStruct(ctypes.Structure):
        _fields_ = [
            ("viscous", real * n),
            ("coulomb_pos", real * n),
            ("coulomb_neg", real * n),
            ("offset", real * n),
            ("std_viscous", real * n),
            ("std_coulomb", real * n),
            ("residual", real * n),
            ("condition", real * n),
            ("samples_pos", ctypes.c_int * n),
            ("samples_neg", ctypes.c_int * n),
            ("accepted", ctypes.c_int * n),
            ("kept", ctypes.c_int * n),
            ("joint", ctypes.c_int),
        ]

    return {
        "controller": ControllerStruct,
        "input": InputStruct,
        "output": OutputStruct,
        "estimate": EstimateStruct,
        "friction": FrictionStruct,
        "params": ParamsStruct,
        "scratch": Scratch,
        "tare_sums": TareSums,
        "payload_sums": PayloadSums,
        "friction_sums": FrictionSums,
    }


class _ArrayField:
    """A parameter or state array: reading gives a numpy view of the C struct, assigning
    copies into it (shape-checked)."""

    def __init__(self, name: str, matrix: bool = False):
        self.name, self.matrix = name, matrix

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return obj._views[self.name]

    def __set__(self, obj, value):
        view = obj._views[self.name]
        value = np.asarray(value)
        if value.shape != view.shape and value.size != 1:
            raise ValueError(f"{self.name} needs shape {view.shape}, got {value.shape}")
        view[...] = value


class _ScalarField:
    """A scalar of one of the binding's C structs: ``where`` names it (``_p`` the caller's
    parameters, ``_c`` the controller, ``_tare_sums`` ...), ``field`` its member (default: the
    attribute's name)."""

    def __init__(self, name: str, kind=float, where: str = "_p", field: str | None = None):
        self.name, self.kind, self.where, self.field = name, kind, where, field or name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return self.kind(getattr(getattr(obj, self.where), self.field))

    def __set__(self, obj, value):
        setattr(getattr(obj, self.where), self.field, self.kind(value))


_REAL_ARRAYS = (
    "kp",
    "kd",
    "kf",
    "ki",
    "kv",
    "tau_max",
    "integral_max",
    "ki_z",
    "z_integral_max",
    "q_min",
    "q_max",
    "qd_max",
    "f_h_bias",
    "f_h_cutoff",
    "payload",
    "dob_max",
    "ns_kp",
    "ns_kd",
    "ns_home",
    "fr_viscous",
    "fr_coulomb_pos",
    "fr_coulomb_neg",
    "jts_armature",
)
_INT_ARRAYS = ("s_e", "s_i")
# state arrays: (struct attribute of Controller, member)
_STATE_ARRAYS = {
    "integral": ("_c", "integral"),
    "z_integral": ("_c", "z_integral"),
    "f_h_filtered": ("_c", "f_h_filtered"),
    "dob_estimate": ("_c", "dob_estimate"),
    "jts_estimate": ("_c", "jts_estimate"),
    "tare_mean": ("_tare_sums", "mean"),
    "ident_atb": ("_payload_sums", "atb"),
    "ident_btb": ("_payload_sums", "btb"),
}
_REAL_SCALARS = (
    "dt",
    "u_lag",
    "manipulability_min",
    "damping",
    "f_max",
    "ref_max",
    "hold_damping",
    "dob_cutoff",
    "fr_width",
    "jts_gain",
    "jts_cutoff",
)
_INPUTS = ("theta", "dtheta", "f_h", "z_d", "u_d", "du_d", "h_d", "tau_s")
_OUTPUTS = (
    "tau",
    "tau_pm",
    "tau_f",
    "z_c",
    "u_c",
    "h_c",
    "f_h",
    "tau_d",
    "tau_fr",
    "tau_jts",
    "manipulability",
)
PARAMETERS = (
    "kp",
    "kd",
    "kf",
    "ki",
    "kv",
    "s_e",
    "s_i",
    "ff_force_dirs",
    "R_e",
    "dt",
    "u_lag",
    "tau_max",
    "integral_max",
    "ki_z",
    "z_integral_max",
    "manipulability_min",
    "damping",
    "q_min",
    "q_max",
    "qd_max",
    "f_max",
    "ref_max",
    "hold_damping",
    "f_h_bias",
    "f_h_cutoff",
    "dob_cutoff",
    "dob_delay",
    "dob_max",
    "payload",
    "ns_kp",
    "ns_kd",
    "ns_home",
    "fr_viscous",
    "fr_coulomb_pos",
    "fr_coulomb_neg",
    "fr_width",
    "jts_gain",
    "jts_cutoff",
    "jts_armature",
)
"""The fields of <prefix>_ctrl_params, in the header's order."""


class Controller:
    """One <prefix>_controller of the C runtime (see the module docstring)."""

    # parameter and state fields (descriptors, attached below the class)
    R_e = _ArrayField("R_e", matrix=True)
    ident_ata = _ArrayField("ident_ata", matrix=True)
    saturated_last = _ScalarField("saturated_last", int, "_c")
    fault = _ScalarField("fault", int, "_c")
    status = _ScalarField("status", int, "_c")
    filter_primed = _ScalarField("filter_primed", int, "_c")
    tare_count = _ScalarField("tare_count", int, "_tare_sums", "count")
    dob_delay = _ScalarField("dob_delay", int)
    ff_force_dirs = _ScalarField("ff_force_dirs", int)
    dob_steps = _ScalarField("dob_steps", int, "_c")
    ident_count = _ScalarField("ident_count", int, "_payload_sums", "count")
    z_integral_on = _ScalarField("z_integral_on", int, "_c")

    @property
    def tare_active(self) -> int:
        """1 while a tare runs (the controller holds the binding's tare sums)."""
        return int(bool(self._c.tare))

    @property
    def ident_active(self) -> int:
        """1 while a payload identification runs."""
        return int(bool(self._c.ident))

    @property
    def fid_active(self) -> int:
        """1 while a friction identification runs."""
        return int(bool(self._c.fid))

    def __init__(
        self,
        directory: str | Path = DEFAULT_GENERATED,
        precision: str | None = None,
        cc: str = "gcc",
    ):
        if shutil.which(cc) is None:
            raise RuntimeError(f"C compiler {cc!r} not found")
        self.directory = Path(directory)
        self.manifest = json.loads((self.directory / "manifest.json").read_text(encoding="utf-8"))
        m = self.manifest
        self.precision = precision or m["precision"]
        self.prefix, self.r, self.n = m["prefix"], m["r"], m["n"]
        self.nu = 6 * self.r
        self.library_path = build(self.directory, self.precision, cc)
        self._lib = ctypes.CDLL(str(self.library_path))
        self.dtype = np.float32 if self.precision == "float" else np.float64
        real = ctypes.c_float if self.precision == "float" else ctypes.c_double
        types = _structs(m, real)
        self._check_layout(types)
        self._params_size = ctypes.sizeof(types["params"])
        # the controller, the caller's parameters, the scratch and the calibrations' sums: this
        # object owns them all (the controller points at the scratch and, while a calibration
        # runs, at its sums)
        self._c, self._p, self._s = types["controller"](), types["params"](), types["scratch"]()
        self._tare_sums, self._payload_sums = types["tare_sums"](), types["payload_sums"]()
        self._friction_sums = types["friction_sums"]()
        self._in, self._out, self._est = types["input"](), types["output"](), types["estimate"]()
        self._fric = types["friction"]()
        p = self.prefix
        self._defaults = self._fn(f"{p}_ctrl_defaults", [ctypes.c_void_p], None)
        self._init = self._fn(f"{p}_ctrl_init", [ctypes.c_void_p] * 2)
        self._params_get = self._fn(f"{p}_ctrl_params_get", [ctypes.c_void_p] * 2, None)
        self._validate = self._fn(f"{p}_ctrl_validate", [ctypes.c_void_p])
        self._commit = self._fn(f"{p}_ctrl_commit", [ctypes.c_void_p] * 2)
        self._set_frame = self._fn(f"{p}_ctrl_set_contact_frame", [ctypes.c_void_p] * 2)
        self._frame_buf = (real * 9)()
        self._reset = self._fn(f"{p}_ctrl_reset", [ctypes.c_void_p], None)
        self._step = self._fn(f"{p}_ctrl_step", [ctypes.c_void_p] * 3)
        self._tare_begin = self._fn(f"{p}_ctrl_tare_begin", [ctypes.c_void_p] * 2)
        self._tare_add = self._fn(f"{p}_ctrl_tare_add", [ctypes.c_void_p] * 3)
        self._tare_end = self._fn(f"{p}_ctrl_tare_end", [ctypes.c_void_p])
        self._tare_buf = (real * self.nu)(), (real * self.nu)()
        self._payload_begin = self._fn(f"{p}_ctrl_payload_begin", [ctypes.c_void_p] * 2)
        self._payload_add = self._fn(f"{p}_ctrl_payload_add", [ctypes.c_void_p] * 3)
        self._payload_end = self._fn(f"{p}_ctrl_payload_end", [ctypes.c_void_p] * 2)
        self._payload_valid = self._fn(f"{p}_ctrl_payload_valid", [ctypes.c_void_p])
        self._friction_begin = self._fn(
            f"{p}_ctrl_friction_begin", [ctypes.c_void_p, ctypes.c_void_p, real]
        )
        self._friction_add = self._fn(f"{p}_ctrl_friction_add", [ctypes.c_void_p] * 3)
        self._friction_end = self._fn(f"{p}_ctrl_friction_end", [ctypes.c_void_p] * 2)
        self._friction_buf = (real * self.n)(), (real * self.n)()
        self._ident_buf = (
            (real * self.n)(),
            (real * self.nu)(),
            (real * len(m["payload_default"]))(),
        )
        self._views = {}
        for name in _REAL_ARRAYS + _INT_ARRAYS:
            self._views[name] = np.ctypeslib.as_array(getattr(self._p, name))
        for name, (where, field) in _STATE_ARRAYS.items():
            self._views[name] = np.ctypeslib.as_array(getattr(getattr(self, where), field))
        if self.nu == 6:
            self._views["s_i"] = self._views["s_i"][:0]
        self._views["R_e"] = np.ctypeslib.as_array(self._p.R_e).reshape((3, 3), order="F")
        self._views["ident_ata"] = np.ctypeslib.as_array(self._payload_sums.ata).reshape(
            (4, 4), order="F"
        )
        self._in_views = {k: np.ctypeslib.as_array(getattr(self._in, k)) for k in _INPUTS}
        self._out_views = {
            k: np.ctypeslib.as_array(getattr(self._out, k)) for k in _OUTPUTS + ("R_a",)
        }
        rc = self.init()  # the defaults committed: a Controller steps as constructed
        if rc != OK:
            raise RuntimeError(f"{p}_ctrl_init / _ctrl_commit returned {rc}")

    def _fn(self, name, argtypes, restype=ctypes.c_int):
        f = getattr(self._lib, name)
        f.argtypes, f.restype = argtypes, restype
        return f

    def _check_layout(self, types: dict):
        probe = self._fn(f"{self.prefix}_ctrl_layout_probe", [ctypes.c_int], ctypes.c_size_t)
        for what, struct, field in _PROBE_FIELDS:
            t = types[struct]
            mine = ctypes.sizeof(t) if field is None else getattr(t, field).offset
            theirs = probe(what)
            if mine != theirs:
                item = f"sizeof {struct}" if field is None else f"offset of {struct}.{field}"
                raise RuntimeError(
                    f"runtime_binding: {item} is {mine} here but {theirs} in C: "
                    "this file and multiarm_runtime.h disagree"
                )

    # ---- the C functions ------------------------------------------------------------------
    def init(self) -> int:
        """<prefix>_ctrl_init (defaults, a cleared state, this object's scratch), the parameter
        fields set to the defaults (<prefix>_ctrl_params_get), then <prefix>_ctrl_commit of
        them: unlike C's ctrl_init, the binding's commits them, as ``step`` refuses fields
        written since the last commit (so a forgotten commit cannot go unseen); returns the
        code (OK)."""
        rc = self._init(ctypes.addressof(self._c), ctypes.addressof(self._s))
        if rc != OK:
            return rc
        self._params_get(ctypes.addressof(self._c), ctypes.addressof(self._p))
        return self.commit()

    def validate(self) -> int:
        """<prefix>_ctrl_validate of the parameter fields (changes nothing): OK or the first
        error code (ERR_GAIN, ERR_PERIOD, ...)."""
        return self._validate(ctypes.addressof(self._p))

    def commit(self) -> int:
        """<prefix>_ctrl_commit of the parameter fields: on OK they become the ones the steps
        run; any other code leaves the controller without committed parameters (its steps
        fault with FAULT_PARAMS until a commit succeeds). Returns the code."""
        return self._commit(ctypes.addressof(self._c), ctypes.addressof(self._p))

    def _take_committed(self, *names: str) -> None:
        """The committed values of ``names`` into the parameter fields (what a calibration's
        end or the contact frame committed: the fields show them, other pending writes stay
        pending)."""
        for name in names:
            member = getattr(type(self._p), name)
            ctypes.memmove(
                ctypes.addressof(self._p) + member.offset,
                ctypes.addressof(self._c.active) + member.offset,
                member.size,
            )

    def check(self) -> None:
        """commit(), raising ValueError with the code's name when the parameters are bad."""
        rc = self.commit()
        if rc != OK:
            raise ValueError(f"{self.prefix}_ctrl_commit: {CODE_NAMES.get(rc, rc)}")

    def set_contact_frame(self, R_e) -> int:
        """<prefix>_ctrl_set_contact_frame: R_e (3x3) checked and committed alone; OK, or
        ERR_FRAME (not a rotation: the controller is then uncommitted, as after a refused
        commit)."""
        x = np.asarray(R_e, dtype=float)
        if x.shape != (3, 3):
            raise ValueError(f"set_contact_frame: R_e needs shape (3, 3), got {x.shape}")
        np.ctypeslib.as_array(self._frame_buf)[:] = x.ravel(order="F")
        self._views["R_e"][...] = x  # the field shows the frame, set or refused
        return self._set_frame(ctypes.addressof(self._c), ctypes.addressof(self._frame_buf))

    def pending(self) -> bool:
        """Whether the parameter fields differ from the committed ones (written since the last
        commit, which the steps do not see)."""
        mine = ctypes.string_at(ctypes.addressof(self._p), self._params_size)
        return mine != ctypes.string_at(ctypes.addressof(self._c.active), self._params_size)

    def reset(self) -> None:
        """<prefix>_ctrl_reset: clears the integral, the latched fault and the flags."""
        self._reset(ctypes.addressof(self._c))

    def tare_begin(self) -> int:
        """<prefix>_ctrl_tare_begin: start a tare (discards earlier samples); returns OK."""
        return self._tare_begin(ctypes.addressof(self._c), ctypes.addressof(self._tare_sums))

    def tare_add(self, f_h_raw, f_h_expected=None) -> int:
        """<prefix>_ctrl_tare_add: one sample of raw - expected (expected None: zeros); OK, or
        ERR_TARE (no tare begun, or a value not finite or beyond f_max: not counted)."""
        raw_buf, exp_buf = self._tare_buf
        for buf, value in ((raw_buf, f_h_raw), (exp_buf, f_h_expected)):
            if value is None:
                continue
            x = np.asarray(value, dtype=float).ravel()
            if x.size != self.nu:
                raise ValueError(f"tare_add: needs {self.nu} values, got {x.size}")
            np.ctypeslib.as_array(buf)[:] = x
        exp_ptr = None if f_h_expected is None else ctypes.addressof(exp_buf)
        return self._tare_add(ctypes.addressof(self._c), ctypes.addressof(raw_buf), exp_ptr)

    def tare_end(self) -> int:
        """<prefix>_ctrl_tare_end: f_h_bias = the mean; OK, ERR_TARE (no tare or no samples) or
        ERR_BIAS (mean beyond f_max); f_h_bias is unchanged on an error."""
        rc = self._tare_end(ctypes.addressof(self._c))
        if rc == OK:
            self._take_committed("f_h_bias")
        return rc

    def tare(self, samples_raw, samples_expected=None) -> int:
        """A whole tare over the rows of ``samples_raw`` (K x 6r; expected: K x 6r or None);
        the first error code of an add, or tare_end's code."""
        self.tare_begin()
        raw = np.atleast_2d(np.asarray(samples_raw, dtype=float))
        for k, row in enumerate(raw):
            rc = self.tare_add(
                row, None if samples_expected is None else np.atleast_2d(samples_expected)[k]
            )
            if rc != OK:
                self.tare_end()
                return rc
        return self.tare_end()

    def payload_begin(self) -> int:
        """<prefix>_ctrl_payload_begin: start a payload identification (discards samples)."""
        return self._payload_begin(ctypes.addressof(self._c), ctypes.addressof(self._payload_sums))

    def payload_add(self, theta, f_h) -> int:
        """<prefix>_ctrl_payload_add: one sample of the object at rest, in contact with nothing
        (theta n, raw wrist wrenches f_h 6r, hand axes; f_h_bias is subtracted); OK, or
        ERR_IDENT (no identification begun, or a value not finite or out of range)."""
        th_buf, f_buf, _ = self._ident_buf
        for buf, value, size, name in (
            (th_buf, theta, self.n, "theta"),
            (f_buf, f_h, self.nu, "f_h"),
        ):
            x = np.asarray(value, dtype=float).ravel()
            if x.size != size:
                raise ValueError(f"payload_add: {name} needs {size} values, got {x.size}")
            np.ctypeslib.as_array(buf)[:] = x
        return self._payload_add(
            ctypes.addressof(self._c), ctypes.addressof(th_buf), ctypes.addressof(f_buf)
        )

    def payload_end(self) -> dict:
        """<prefix>_ctrl_payload_end: the least-squares estimate; writes ``payload`` on OK.
        Returns rc (OK, ERR_IDENT: no samples, rank < 4 or condition above
        PAYLOAD_COND_MAX; ERR_PAYLOAD: the estimate is not physical), mass, com (3),
        condition, rank, samples, residual_force (N), residual_moment (N m)."""
        rc = self._payload_end(ctypes.addressof(self._c), ctypes.addressof(self._est))
        if rc == OK:
            self._take_committed("payload")
        e = self._est
        return {
            "rc": int(rc),
            "mass": float(e.mass),
            "com": np.array(e.com[:], dtype=float),
            "condition": float(e.condition),
            "rank": int(e.rank),
            "samples": int(e.samples),
            "residual_force": float(e.residual_force),
            "residual_moment": float(e.residual_moment),
        }

    def identify_payload(self, samples) -> dict:
        """A whole identification over ``samples``, an iterable of (theta, f_h) at rest; the
        first error code of an add is returned as rc (the identification then ended), else
        payload_end's result."""
        self.payload_begin()
        for theta, f_h in samples:
            rc = self.payload_add(theta, f_h)
            if rc != OK:
                res = self.payload_end()
                res["rc"] = rc
                return res
        return self.payload_end()

    def payload_valid(self, payload) -> bool:
        """<prefix>_ctrl_payload_valid: whether ``payload`` (10) passes the runtime's checks."""
        buf = self._ident_buf[2]
        x = np.asarray(payload, dtype=float).ravel()
        if x.size != len(buf):
            raise ValueError(f"payload_valid: needs {len(buf)} values, got {x.size}")
        np.ctypeslib.as_array(buf)[:] = x
        return bool(self._payload_valid(ctypes.addressof(buf)))

    def friction_begin(self, speed_min: float) -> int:
        """<prefix>_ctrl_friction_begin: start a friction identification (discards samples);
        samples with |v| < speed_min (rad/s) are not used."""
        return self._friction_begin(
            ctypes.addressof(self._c), ctypes.addressof(self._friction_sums), float(speed_min)
        )

    def friction_add(self, v, tau_friction) -> int:
        """<prefix>_ctrl_friction_add: one recorded sample (joint velocities v and the friction
        torques, n each). ctrl_step adds its own samples while an identification runs."""
        v_buf, y_buf = self._friction_buf
        for buf, value, name in ((v_buf, v, "v"), (y_buf, tau_friction, "tau_friction")):
            x = np.asarray(value, dtype=float).ravel()
            if x.size != self.n:
                raise ValueError(f"friction_add: {name} needs {self.n} values, got {x.size}")
            np.ctypeslib.as_array(buf)[:] = x
        return self._friction_add(
            ctypes.addressof(self._c), ctypes.addressof(v_buf), ctypes.addressof(y_buf)
        )

    def friction_end(self) -> dict:
        """<prefix>_ctrl_friction_end: the per-joint fit; writes fr_viscous, fr_coulomb_pos and
        fr_coulomb_neg on OK where the fit shows the prior wrong. Returns rc (OK or
        ERR_FRICTION), joint (the first refused, -1 when all passed) and per joint viscous,
        coulomb_pos, coulomb_neg, offset, std_viscous, std_coulomb, residual, condition,
        samples_pos, samples_neg, accepted and kept (bool: the fit within MA_FRICTION_SIGMA
        standard errors of the prior, which stays)."""
        rc = self._friction_end(ctypes.addressof(self._c), ctypes.addressof(self._fric))
        if rc == OK:
            self._take_committed("fr_viscous", "fr_coulomb_pos", "fr_coulomb_neg")
        e = self._fric
        out = {"rc": int(rc), "joint": int(e.joint)}
        for name, _ in e._fields_[:-1]:
            out[name] = np.array(getattr(e, name)[:], dtype=float)
        out["accepted"] = out["accepted"].astype(bool)
        out["kept"] = out["kept"].astype(bool)
        return out

    def step(self, theta, dtheta, f_h, z_d, u_d, du_d, h_d, tau_s=None) -> dict:
        """<prefix>_ctrl_step on one set of inputs (each a vector: theta, dtheta n; the others
        6r; tau_s n, the link-side joint torques, read only with jts_gain > 0; None: zeros);
        returns the outputs (copies) with rc, status, fault and the flag names. Raises
        RuntimeError when a committed controller's parameter fields were written since the
        commit (``pending``): the C step would run the committed ones and ignore the writes,
        which in Python is always a forgotten commit() / check()."""
        if self._c.committed and self.pending():
            raise RuntimeError(
                f"{self.prefix}: parameter fields written since the last commit(); call commit() "
                "or check() (the step runs the committed parameters only)"
            )
        tau_s = np.zeros(self.n) if tau_s is None else tau_s
        values = (theta, dtheta, f_h, z_d, u_d, du_d, h_d, tau_s)
        for name, value in zip(_INPUTS, values, strict=True):
            view = self._in_views[name]
            x = np.asarray(value, dtype=float).ravel()
            if x.size != view.size:
                raise ValueError(f"step: {name} needs {view.size} values, got {x.size}")
            view[:] = x
        rc = self._step(
            ctypes.addressof(self._c), ctypes.addressof(self._in), ctypes.addressof(self._out)
        )
        res = {k: self._out_views[k].copy() for k in _OUTPUTS}
        res["R_a"] = self._out_views["R_a"].reshape((3, 3), order="F").copy()
        res["status"] = int(self._out.status)
        res["fault"] = int(self._out.fault)
        res["rc"] = int(rc)
        res["flags"] = flag_names(res["status"])
        return res

    # ---- conveniences ---------------------------------------------------------------------
    def params(self) -> dict:
        """A snapshot (copies) of every parameter field."""
        return {
            k: (np.array(getattr(self, k)) if k not in _REAL_SCALARS else getattr(self, k))
            for k in PARAMETERS
        }

    def set_params(self, **values) -> None:
        """Assign parameter fields by name (arrays are shape-checked; a scalar broadcasts)."""
        for k, v in values.items():
            if k not in PARAMETERS:
                raise AttributeError(f"no parameter {k!r} (one of {', '.join(PARAMETERS)})")
            setattr(self, k, v)

    @property
    def model(self):
        """The generated folder's own functions (generator.codegen.binding.GeneratedModel), loaded
        on
        first use."""
        if not hasattr(self, "_model"):
            self._model = load(self.directory, self.precision)
        return self._model


for _name in (*_REAL_ARRAYS, *_INT_ARRAYS, *_STATE_ARRAYS):
    setattr(Controller, _name, _ArrayField(_name))
for _name in _REAL_SCALARS:
    setattr(Controller, _name, _ScalarField(_name))
del _name
