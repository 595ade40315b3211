"""Rendering of the emitted files: the header, the source (cleaned CasADi code plus typed
wrappers), CMakeLists.txt, README.md and manifest.json."""

from __future__ import annotations

import json
import re
import textwrap

import casadi as ca
import numpy as np

from .. import __version__
from . import embed
from .api import API_VERSION, Arg, Spec
from .cleanup import CleanSource

# =============================================================================================
# Rendering
# =============================================================================================


def _c_comment_text(s: str) -> str:
    return s.replace("*/", "* /")


def _dims(a: Arg) -> str:
    if a.size == 1:
        return "1"
    if a.cols == 1:
        return f"{a.rows}"
    return f"{a.rows}x{a.cols}"


def _storage_note(a: Arg) -> str:
    if a.size == 1:
        return "scalar"
    if a.cols == 1:
        return f"vector of {a.rows}"
    return f"{a.rows} x {a.cols} matrix, column-major: element (i, j) at [i + {a.rows}*j]"


def _wrap_call(head: str, params: list[str], tail: str, width: int = 100) -> str:
    """``head(p1, p2, ...)tail`` wrapped at ``width`` with continuation lines aligned."""
    indent = " " * (len(head) + 1)
    lines, cur = [], head + "("
    for k, prm in enumerate(params):
        piece = prm + (", " if k < len(params) - 1 else ")" + tail)
        if len(cur) + len(piece.rstrip()) > width and cur.strip() != head + "(":
            lines.append(cur.rstrip())
            cur = indent
        cur += piece
    lines.append(cur)
    return "\n".join(lines)


PAYLOAD_INPUT = "payload"
"""The input holding the object's inertial parameters; its size is written <PREFIX>_NPAYLOAD."""


def _prototype(prefix: str, s: Spec, tail: str = "") -> str:
    real = f"{prefix}_real"
    params = [
        f"const {real} {a.name}[{prefix.upper()}_NPAYLOAD]"
        if a.name == PAYLOAD_INPUT
        else f"const {real} {a.name}[{a.size}]"
        for a in s.inputs
    ]
    params += [f"{real} {a.name}[{a.size}]" for a in s.outputs]
    params.append(f"{prefix}_{s.work_type} *work")
    return _wrap_call(f"int {prefix}_{s.name}", params, tail)


def _comment_lines(text: str, first: str, rest: str, width: int = 100) -> list[str]:
    return textwrap.wrap(
        _c_comment_text(text),
        width=width,
        initial_indent=first,
        subsequent_indent=rest,
        break_on_hyphens=False,
    )


def _doc(prefix: str, s: Spec) -> str:
    lines = ["/**"] + _comment_lines(f"{prefix}_{s.name}: {s.summary}.", " * ", " *   ")
    for kind, args in (("in ", s.inputs), ("out", s.outputs)):
        for a in args:
            lines += _comment_lines(
                f"{kind} {a.name} [{_dims(a)}]: {a.meaning}; {_storage_note(a)}.",
                " * ",
                " *       ",
            )
    lines.append(f" * Returns 0. work: scratch ({prefix}_{s.work_type}).")
    lines.append(" */")
    return "\n".join(lines)


def _step_work_names(ctx: dict) -> list[str]:
    """The step-work functions, per-arm ones once as arm<k>_<name>."""
    names = [s.name for s in ctx["specs"] if s.step_work and s.arm is None]
    arm = [s.name.split("_", 1)[1] for s in ctx["specs"] if s.step_work and s.arm == 0]
    return names + [f"arm<k>_{k}" for k in arm]


def _initializer(values, macro: str) -> str:
    """A C initialiser list of literals wrapped in the precision macro, ±inf as ±1e9."""
    vals = [float(np.clip(v, -1e9, 1e9)) for v in values]
    return "{" + ", ".join(f"{macro}({v!r})" for v in vals) + "}"


def render_header(ctx: dict) -> str:
    """The model's public header (dimension macros, the function declarations) from the
    render context ``ctx``.

    Long because it is the emitted header as one template, read top to bottom in the order of the
    C it writes."""
    p, P = ctx["prefix"], ctx["prefix"].upper()
    default = 1 if ctx["precision"] == "float" else 0
    arm_macros = "\n".join(f"#define {P}_N_ARM{i} {ni}" for i, ni in enumerate(ctx["joints"]))
    offs = np.cumsum([0] + list(ctx["joints"]))
    off_macros = "\n".join(
        f"#define {P}_OFFSET_ARM{i} {int(offs[i])}" for i in range(len(ctx["joints"]))
    )
    sz, st = ctx["work"], ctx["work_step"]
    groups = []
    current = None
    for s in ctx["specs"]:
        if s.group != current:
            current = s.group
            if s.group == "system":
                groups.append(
                    "/* ---- system functions -------------------------------------------------- */"
                )
            else:
                groups.append(
                    f"/* ---- arm {s.arm} (type {ctx['arm_types'][s.arm]}, "
                    f"{ctx['joints'][s.arm]} joints) -------------------------------"
                    "--- */"
                )
        groups.append(_doc(p, s))
        groups.append(_prototype(p, s, ";") + "\n")
    api = "\n".join(groups)
    intro = [
        f'{p}.h: C API of the multi-arm model of system "{ctx["system"]}". Generated by '
        f"multiarm {__version__} (`multiarm generate`) with CasADi {ca.__version__}; do "
        "not edit. See README.md and manifest.json in this folder."
    ]
    conventions = [
        f"Every function is  int {p}_<name>(inputs..., outputs..., {p}_work *work)  and returns 0;"
        f" the functions the C runtime calls (its step, the split step, its identifications: "
        f"{', '.join(_step_work_names(ctx))}) take {p}_step_work instead, sized for them alone.",
        f"Arrays are plain {p}_real arrays; matrices are stored column-major (element (i, j) of "
        "an m x n matrix at [i + m*j]); sizes are given in each prototype.",
        "An output pointer may be NULL (that output is not written); an input pointer may be "
        "NULL (read as zeros). Inputs and outputs must not overlap.",
        "work is caller-owned scratch (no heap, no global state): one per concurrent caller; "
        "it needs no initialisation and carries nothing between calls.",
        "World frame Sigma0 unless said otherwise; wrenches [force; moment], twists [v; w].",
        f"Names: every symbol and macro starts with {p}_ / {P}_. System functions carry the "
        "paper's symbols (H, L, J, J_e, D_h, D_e, M_a, N_a, Psi, Jdot_qdot for Jdot theta-dot, "
        "Jpinv for J^+), as do their arguments (theta, dtheta, tau, f_h, ...); per-arm functions "
        "are arm<k>_<f>, <f> the per-arm model Function they wrap (fk, jacobian, Jdot_qdot, "
        "mass_matrix, bias, bundle, inverse_dynamics), with outputs named by the paper's "
        "symbols (T, J, Jdot_qdot, D, E, tau). docs/model.md of the multiarm repository has the "
        "notation table.",
    ]
    top = _comment_lines(intro[0], "/* ", " * ") + [" *", " * Conventions"]
    for c in conventions:
        top += _comment_lines(c, " * - ", " *   ")
    top.append(" */")
    prec = _comment_lines(
        f"{P}_SINGLE_PRECISION = 1 selects float (calls sinf, cosf, sqrtf, "
        f"...), 0 double. Define it on the command line "
        f"(-D{P}_SINGLE_PRECISION=1) for the library AND its users.",
        " * ",
        " * ",
    )
    prec[-1] += " */"
    desc = _comment_lines(
        "sha256 over the contents of every input (the system file, each arm file, each URDF; "
        "manifest.json `inputs`) and the model options (`model_options`: "
        + ", ".join(f"{k} = {json.dumps(v)}" for k, v in ctx["model_options"].items())
        + "); manifest.json `description_sha256`. A string literal (empty for a system built "
        "in memory).",
        " * ",
        " * ",
    )
    desc[-1] += " */"
    desc_text = "\n".join(desc)
    work_text = (
        "\n".join(
            _comment_lines(
                "Scratch of one call: pointer slots for CasADi's arg/res and its integer and real "
                f"work. {p}_work serves every function that takes it; {p}_step_work, sized for the "
                f"functions the C runtime calls ({P}_SZ_*_STEP), serves those (the runtime's "
                "controller holds one).",
                "/* ",
                " * ",
            )
        )
        + " */"
    )
    digest = '"' + (ctx["description_sha256"] or "") + '"'
    top_text = "\n".join(top)
    prec_text = "\n".join(prec)
    return f"""{top_text}
#ifndef {P}_H
#define {P}_H

#include <stdint.h> /* the split step's message header */

#ifdef __cplusplus
extern "C" {{
#endif

/* ---- precision: the one switch ---------------------------------------------------------
{prec_text}
#ifndef {P}_SINGLE_PRECISION
#define {P}_SINGLE_PRECISION {default} /* generated with --precision {ctx["precision"]} */
#endif
#if {P}_SINGLE_PRECISION
typedef float {p}_real;
#define {P}_C(x) x##f
#define {P}_C2(x, xf) xf##f
#define {P}_MATH(fn) fn##f
#else
typedef double {p}_real;
#define {P}_C(x) x
#define {P}_C2(x, xf) x
#define {P}_MATH(fn) fn
#endif

/* ---- API version: changes whenever a prototype below changes ------------------------- */
#define {P}_API_VERSION {API_VERSION}
/* The multiarm package that generated this folder (its version, a string literal). */
#define {P}_GENERATOR_VERSION "{__version__}"

/* ---- what this model was generated from ------------------------------------------------
{desc_text}
#define {P}_DESCRIPTION_SHA256 {digest}

/* ---- dimensions ------------------------------------------------------------------------ */
#define {P}_R {ctx["r"]} /* number of arms */
#define {P}_N {ctx["n"]} /* joints in all; theta holds arm 0's joints first */
{arm_macros}
{off_macros}
#define {P}_NU {6 * ctx["r"]} /* size of z, u, h: 6 r */
#define {P}_NTERMS {ctx["terms"]} /* size of the step terms measure passes to control */
/* The object's inertial parameters, input `payload` of the functions that use them:
 * [m, c_x, c_y, c_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz] = mass (kg), centre of mass c from
 * O_a in the object frame (m), inertia about the centre of mass in object-frame axes (kg m^2;
 * I_xy etc. are the off-diagonal entries of the inertia matrix). PAYLOAD_DEFAULT is the
 * system description's object, as an initialiser:
 *   {p}_real payload[{P}_NPAYLOAD] = {P}_PAYLOAD_DEFAULT; */
#define {P}_NPAYLOAD {len(ctx["payload"])}
#define {P}_PAYLOAD_DEFAULT {_initializer(ctx["payload"], P + "_C")}
/* Gravity g in the world frame (m/s^2), as an initialiser. */
#define {P}_GRAVITY {_initializer(ctx["gravity"], P + "_C")}
/* The system's home configuration theta (rad or m; arm 0's joints first), at which every grasp
 * closes, as an initialiser:  static const {p}_real home[{P}_N] = {P}_HOME; */
#define {P}_HOME {_initializer(ctx["home"], P + "_C")}
/* Each arm's base pose in the world frame Sigma0: a 4 x 4 homogeneous transform stored
 * column-major (element (i, j) of arm k's at [16*k + i + 4*j]), arm 0 first, as an initialiser:
 *   static const {p}_real bases[16 * {P}_R] = {P}_BASE_POSES; */
#define {P}_BASE_POSES {_initializer(ctx["bases"], P + "_C")}
/* Joint limits of the arm descriptions (rad or m; +-1e9 where unlimited), as initialisers:
 *   static const {p}_real lo[{P}_N] = {P}_JOINT_LOWER; */
#define {P}_JOINT_LOWER {_initializer(ctx["lower"], P + "_C")}
#define {P}_JOINT_UPPER {_initializer(ctx["upper"], P + "_C")}
/* Joint torque limits of the arm descriptions, |tau_j| <= limit j (`effort`: N m, or N for a
 * prismatic joint; 1e9 where the description gives none), as an initialiser. */
#define {P}_TAU_MAX {_initializer(ctx["effort"], P + "_C")}
/* Joint speed limits of the arm descriptions, |dtheta_j| <= limit j (`velocity`: rad/s, or m/s
 * for a prismatic joint; 1e9 where the description gives none), as an initialiser. */
#define {P}_QD_MAX {_initializer(ctx["velocity"], P + "_C")}
/* An upper bound of |J_h J_h^T|_2 (spectral norm) over every arm and every configuration
 * within the joint limits (sum over joints of 1 + the squared distance bound to the hand): the
 * runtime's smallest admissible damping of the damped inverse follows from it. */
#define {P}_JJT_NORM_MAX {P}_C({float(ctx["jjt_bound"])!r})
/* Per-arm tables for code that loops over the arms (e.g. the runtime's disturbance observer):
 * first joint and joint count of each arm, the largest joint count. */
#define {P}_ARM_OFFSETS {{{", ".join(str(int(o)) for o in offs[:-1])}}}
#define {P}_ARM_JOINTS {{{", ".join(str(int(j)) for j in ctx["joints"])}}}
#define {P}_N_ARM_MAX {max(ctx["joints"])}

/* ---- work sizes (maxima over all functions below) -------------------------------------- */
#define {P}_SZ_ARG {sz["sz_arg"]}
#define {P}_SZ_RES {sz["sz_res"]}
#define {P}_SZ_IW {sz["sz_iw"]}
#define {P}_SZ_W {sz["sz_w"]}
/* ... and over the functions that take {p}_step_work (those the C runtime calls) */
#define {P}_SZ_ARG_STEP {st["sz_arg"]}
#define {P}_SZ_RES_STEP {st["sz_res"]}
#define {P}_SZ_IW_STEP {st["sz_iw"]}
#define {P}_SZ_W_STEP {st["sz_w"]}

{work_text}
{_work_struct(p, "work", "", sz)}
{_work_struct(p, "step_work", "_STEP", st)}

{api}
{_split_tables(ctx)}

#ifdef __cplusplus
}}
#endif

#endif /* {P}_H */
"""


def _work_struct(p: str, name: str, suffix: str, sizes: dict) -> str:
    """typedef struct <p>_<name>: CasADi's arg / res slots and iw / w arrays, sized by
    <P>_SZ_*<suffix> (an array of 1 where a size is 0)."""
    P = p.upper()

    def size(key: str) -> str:
        return f"{P}_SZ_{key.upper()}{suffix}" if sizes[f"sz_{key}"] else "1"

    return (
        f"typedef struct {p}_{name} {{\n"
        f"  const {p}_real *arg[{P}_SZ_ARG{suffix}];\n"
        f"  {p}_real *res[{P}_SZ_RES{suffix}];\n"
        f"  int iw[{size('iw')}];\n"
        f"  {p}_real w[{size('w')}];\n"
        f"}} {p}_{name};"
    )


def _split_tables(ctx: dict) -> str:
    """The split step's per-arm tables (one board per arm): step-term sizes and the
    arm<i>_measure / _torque / _torque_dls entry points in arm order."""
    p, P, r = ctx["prefix"], ctx["prefix"].upper(), len(ctx["joints"])
    sizes = "\n".join(f"#define {P}_NTERMS_ARM{i} {n}" for i, n in enumerate(ctx["arm_terms"]))

    def table(k: str) -> str:
        return "{" + ", ".join(f"{p}_arm{i}_{k}" for i in range(r)) + "}"

    return f"""/* The split step (one board per arm): arm i's step terms (output of arm<i>_measure,
 * input of arm<i>_torque and arm<i>_rnea; arm i's are at the sum of the earlier arms' sizes in
 * measure's terms), their largest size, the object's (output of couple), and the per-arm entry
 * points in arm order as initialisers of tables of pointers to functions. */
{sizes}
#define {P}_ARM_NTERMS {{{", ".join(str(n) for n in ctx["arm_terms"])}}}
#define {P}_NTERMS_ARM_MAX {max(ctx["arm_terms"])}
#define {P}_NOBJECT {ctx["terms"] - sum(ctx["arm_terms"])}
#define {P}_ARM_MEASURES {table("measure")}
#define {P}_ARM_TORQUES {table("torque")}
#define {P}_ARM_TORQUES_DLS {table("torque_dls")}
#define {P}_ARM_RNEAS {table("rnea")}
/* The split step's one message per board and step (up: arm i's board to every board; the
 * object-level couple runs redundantly on every board, so there is no message down). C99 has
 * no portable packing, so the layout needs none: an 8-byte header, then {P}_MSG_NREAL reals
 * (4- or 8-byte aligned after 8 bytes: no padding on any ABI with natural alignment; the size
 * check below refuses to compile where there would be). Offsets of the reals in data[]:
 * p_b (3), R_b (9, column-major), s_b (6), f_b (6), w (1), the outputs of arm<i>_measure. The
 * fields are in the host's byte order (boards of one architecture copy the struct as bytes).
 * Bytes: {P}_MSG_UP_SIZE, 108 in float, 208 in double. */
#define {P}_MSG_P_B 0
#define {P}_MSG_R_B 3
#define {P}_MSG_S_B 12
#define {P}_MSG_F_B 18
#define {P}_MSG_W 24
#define {P}_MSG_NREAL 25
typedef struct {p}_msg_up {{
  uint32_t seq;   /* the sender's step number: every board expects its own */
  uint16_t arm;   /* the sender's arm */
  uint16_t flags; /* bits 0-7: the sender's fault (0 none), bit 8: its previous step saturated */
  {p}_real data[{P}_MSG_NREAL];
}} {p}_msg_up;
#define {P}_MSG_UP_SIZE (8u + {P}_MSG_NREAL * (unsigned)sizeof({p}_real))
typedef char {p}_msg_up_size_check[sizeof({p}_msg_up) == {P}_MSG_UP_SIZE ? 1 : -1];"""


def _wrapper(prefix: str, s: Spec) -> str:
    body = [_prototype(prefix, s, " {")]
    for k, a in enumerate(s.inputs):
        body.append(f"  work->arg[{k}] = {a.name};")
    for k, a in enumerate(s.outputs):
        body.append(f"  work->res[{k}] = {a.name};")
    body.append(f"  return {prefix}_{s.kernel}_casadi(work->arg, work->res, work->iw, work->w, 0);")
    body.append("}")
    return "\n".join(body)


def render_source(ctx: dict, clean: CleanSource) -> str:
    p = ctx["prefix"]
    wrappers = "\n\n".join(_wrapper(p, s) for s in ctx["specs"])
    return f"""/* {p}.c: the multi-arm model of system "{ctx["system"]}" (see {p}.h).
 * Generated by multiarm {__version__} (`multiarm generate`); do not edit.
 * The CasADi part below was generated by CasADi {ca.__version__} and post-processed (static
 * functions, precision-neutral literals and libm calls). It consists of content generated by
 * the CasADi runtime (not copyrighted) and template code copied from CasADi's source,
 * permissively licensed (MIT-0).
 */
#include <math.h>

#include "{p}.h"

#define casadi_real {p}_real
#define casadi_int int
#define CASADI_PREFIX(ID) {p}_cs_##ID

/* ======================== CasADi kernels (internal) ======================== */
{clean.code}
/* ======================== typed wrappers (API) ======================== */

{wrappers}
"""


CMAKE_TEMPLATE = """# {what} "{system}" (multiarm {version}).
# Use:  add_subdirectory({prefix})  then  target_link_libraries(app PRIVATE {prefix}::{link})
# Targets: {targets}.
# Adding this folder again (or after runtime_c/ added it) is harmless; another model with the
# prefix {prefix} in the same project is an error.
# Precision: -D{P}_SINGLE_PRECISION=ON|OFF (default {default_onoff}, from --precision {precision}).
cmake_minimum_required(VERSION {cmake_minimum})
if(TARGET {prefix}_model)
  get_target_property(_{prefix}_there {prefix}_model SOURCE_DIR)
  get_filename_component(_{prefix}_there "${{_{prefix}_there}}" REALPATH)
  get_filename_component(_{prefix}_here "${{CMAKE_CURRENT_SOURCE_DIR}}" REALPATH)
  if(NOT _{prefix}_there STREQUAL _{prefix}_here)
    message(FATAL_ERROR "{prefix}: ${{_{prefix}_there}} defines a model with this prefix already; "
                        "generate one of the two with another --prefix")
  endif()
  return()
endif()
project({prefix} LANGUAGES C)
# Built on its own with no build type, the model would compile unoptimised (several times
# slower); as a subproject it takes the parent's choice, never this one.
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR AND NOT CMAKE_BUILD_TYPE
   AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type (multiarm default: Release)" FORCE)
endif()

option({P}_SINGLE_PRECISION "Build {prefix} in single precision (float)" {default_onoff})

add_library({prefix}_model STATIC {prefix}.c)
add_library({prefix}::model ALIAS {prefix}_model)
target_include_directories({prefix}_model PUBLIC ${{CMAKE_CURRENT_SOURCE_DIR}})
set_target_properties({prefix}_model PROPERTIES OUTPUT_NAME {prefix} C_STANDARD 99
                      C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if({P}_SINGLE_PRECISION)
  target_compile_definitions({prefix}_model PUBLIC {P}_SINGLE_PRECISION=1)
else()
  target_compile_definitions({prefix}_model PUBLIC {P}_SINGLE_PRECISION=0)
endif()
if(NOT MSVC)
  target_link_libraries({prefix}_model PUBLIC m)
endif()
"""


README_TEMPLATE = """# `{prefix}`: generated C for the multi-arm system `{system}`

Generated by `multiarm generate` (multiarm {version}, CasADi {casadi}); do not edit, regenerate.
r = {r} arms, n = {n} joints ({joints}), default precision **{precision}**.

## Build

* Plain: compile `{prefix}.c` with any C99 compiler and link libm
  (`cc -std=c99 -O2 -c {prefix}.c`). Only `<math.h>` is used: no heap, no stdio, no global
  state. With `-ffunction-sections -Wl,--gc-sections` unused functions drop out.
* CMake: `add_subdirectory({prefix})` and `target_link_libraries(app PRIVATE {prefix}::model)`
  (the library target is `{prefix}_model`, its archive `lib{prefix}.a`).
* Precision: `-D{P}_SINGLE_PRECISION=1` (float: calls `sinf`, `cosf`, ...) or `=0` (double);
  the default is {default}. The same value must be seen by the library and by its users
  (CMake option `{P}_SINGLE_PRECISION` does this).

## Calling

```c
#include "{prefix}.h"

static {prefix}_work work;            /* caller-owned scratch, one per concurrent caller */
{prefix}_real theta[{P}_N] = {P}_HOME, dtheta[{P}_N] = {{0}}, sigma[{P}_N] = {{0}};
{prefix}_real H[{P}_N * {P}_NU], L[{P}_N];
/* ... theta, dtheta: the measured joint state ... */
static const {prefix}_real payload[{P}_NPAYLOAD] = {P}_PAYLOAD_DEFAULT;
{prefix}_H(theta, payload, H, &work);   /* H is N x 6r, column-major: H[i + N*j] */
{prefix}_L(theta, dtheta, sigma, payload, L, &work);
```

The control step (what `runtime_c/` does every period) visits each arm once: `measure` returns
the measured z, R_a, u, h and manipulabilities *and* the step terms, from which `control` (or
`control_dls`) computes the law's torques once x_p and x_f are formed:

```c
{prefix}_real f_h[{P}_NU] = {{0}}, sdot_a[6] = {{0}}, z[{P}_NU], R_a[9], u[{P}_NU], h[{P}_NU];
{prefix}_real w[{P}_R], terms[{P}_NTERMS], x_p[{P}_NU] = {{0}}, x_f[{P}_NU] = {{0}};
{prefix}_real tau_pm[{P}_N], tau_f[{P}_N];
static {prefix}_step_work step_work;  /* the scratch of the step's functions (smaller) */
/* payload: the one above, or an identified one (the runtime's ctrl_payload_*) */
{prefix}_measure(theta, dtheta, f_h, sdot_a, payload, z, R_a, u, h, w, terms, &step_work);
/* ... x_p, x_f from the errors (law (7)) ... */
{prefix}_control(terms, sigma, x_p, x_f, payload, tau_pm, tau_f, &step_work);
```

`control` never forms D_i: per arm it solves for the commanded joint acceleration and runs one
recursive Newton-Euler inverse dynamics there, so it returns tau_pm = tau_p + tau_m = H x_p + L
and tau_f = J^T J_e x_f (the torque is tau_pm + tau_f).

The object's inertial parameters are a run-time input, `payload[{P}_NPAYLOAD]` =
[m, c_x, c_y, c_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz] (mass, centre of mass from O_a in the
object frame, inertia about the centre of mass in object-frame axes), of every function that
uses them (M_a, N_a, H, L, L_dls, sensor, measure, control, control_dls);
`{P}_PAYLOAD_DEFAULT` is the system description's object.

Every function has the form `int {prefix}_<name>(inputs..., outputs..., {prefix}_work *work)`,
or, for the functions the C runtime calls ({step_functions}), `{prefix}_step_work *work`: a
scratch sized for those alone ({step_bytes}), the one the runtime's controller holds. It
returns 0, reads and writes plain `{prefix}_real` arrays, matrices column-major. Outputs may
be NULL (not written), inputs NULL read as zeros; inputs and outputs must not overlap.
`manifest.json` lists every function with its inputs and outputs (names, shapes, storage,
meaning) and the work sizes, and what the model was generated from: `inputs` (the system file,
each arm file and URDF, with their sha256), `model_options` and `description_sha256` over both
(also `{P}_DESCRIPTION_SHA256` in `{prefix}.h`). Model options:
{options}.

## Functions

| function | inputs | outputs | meaning |
|---|---|---|---|
{table}

Per-arm functions (`{prefix}_arm<i>_*`) work in arm i's base frame, with the gravity of the
system expressed in that frame; arms of one type share one kernel. System functions work in the
world frame Σ0 (docs/model.md of the multiarm repository has the equations).
"""


def _table_row(prefix: str, s: Spec) -> str:
    ins = ", ".join(f"`{a.name}` {_dims(a)}" for a in s.inputs)
    outs = ", ".join(f"`{a.name}` {_dims(a)}" for a in s.outputs)
    return f"| `{prefix}_{s.name}` | {ins} | {outs} | {s.summary} |"


def render_readme(ctx: dict) -> str:
    p = ctx["prefix"]
    text = README_TEMPLATE.format(
        prefix=p,
        P=p.upper(),
        system=ctx["system"],
        version=__version__,
        casadi=ca.__version__,
        r=ctx["r"],
        n=ctx["n"],
        joints=", ".join(f"arm {i}: {ni}" for i, ni in enumerate(ctx["joints"])),
        precision=ctx["precision"],
        default=1 if ctx["precision"] == "float" else 0,
        table="\n".join(_table_row(p, s) for s in ctx["specs"]),
        options=", ".join(f"{k} = {json.dumps(v)}" for k, v in ctx["model_options"].items()),
        step_functions=", ".join(f"`{n}`" for n in _step_work_names(ctx)),
        step_bytes=f"`{p.upper()}_SZ_W_STEP` = {ctx['work_step']['sz_w']} reals of work against "
        f"`{p.upper()}_SZ_W` = {ctx['work']['sz_w']}",
    )
    return text + embed.render_readme_runtime(ctx) if ctx.get("runtime", False) else text


WHAT_MODEL = "Static library of the multi-arm model of system"
WHAT_RUNTIME = "The multi-arm model and the control runtime of system"


def render_cmake(ctx: dict) -> str:
    """The folder's one CMakeLists.txt: the model's static library ``<prefix>_model`` (alias
    ``<prefix>::model``, archive ``lib<prefix>.a``) and, with ``ctx["runtime"]``, the runtime's
    and the example's targets (``embed.render_cmake_runtime``)."""
    p = ctx["prefix"]
    runtime = ctx.get("runtime", False)
    text = CMAKE_TEMPLATE.format(
        prefix=p,
        P=p.upper(),
        what=WHAT_RUNTIME if runtime else WHAT_MODEL,
        link="runtime" if runtime else "model",
        targets=(
            f"{p}::model, {p}::runtime (ALIASes of {p}_model, {p}_runtime), {p}_example"
            if runtime
            else f"{p}::model (ALIAS of {p}_model)"
        ),
        cmake_minimum=embed.CMAKE_MINIMUM if runtime else "3.13",
        system=ctx["system"],
        version=__version__,
        precision=ctx["precision"],
        default_onoff="ON" if ctx["precision"] == "float" else "OFF",
    )
    text += CMAKE_VERIFY.format(
        prefix=p, entries="\n".join(f"  {n}={d}" for n, d in sorted(ctx["compiled_sha256"].items()))
    )
    return text + embed.render_cmake_runtime(ctx) if runtime else text


CMAKE_VERIFY = """
# Every source compiled here is the file multiarm generated (its SHA-256 as in manifest.json):
# an edited file stops the configure, and editing one re-runs it. Regenerate instead.
foreach(_{prefix}_entry
{entries})
  string(REPLACE "=" ";" _{prefix}_pair "${{_{prefix}_entry}}")
  list(GET _{prefix}_pair 0 _{prefix}_file)
  list(GET _{prefix}_pair 1 _{prefix}_want)
  set(_{prefix}_path "${{CMAKE_CURRENT_SOURCE_DIR}}/${{_{prefix}_file}}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${{_{prefix}_path}}")
  if(NOT EXISTS "${{_{prefix}_path}}")
    message(FATAL_ERROR "{prefix}: ${{_{prefix}_file}} is missing; "
                        "regenerate the folder (multiarm generate)")
  endif()
  file(SHA256 "${{_{prefix}_path}}" _{prefix}_got)
  if(NOT _{prefix}_got STREQUAL _{prefix}_want)
    message(FATAL_ERROR "{prefix}: ${{_{prefix}_file}} is not the file multiarm "
                        "generated (SHA-256 ${{_{prefix}_got}}, manifest "
                        "${{_{prefix}_want}}); regenerate the folder instead of editing it")
  endif()
endforeach()
"""


def render_manifest(ctx: dict) -> str:
    p = ctx["prefix"]
    m = {
        "system": ctx["system"],
        "prefix": p,
        "r": ctx["r"],
        "n": ctx["n"],
        "terms": ctx["terms"],
        "payload_layout": list(ctx["payload_layout"]),
        "payload_default": [float(v) for v in ctx["payload"]],
        "gravity": [float(v) for v in ctx["gravity"]],
        "joints_per_arm": list(ctx["joints"]),
        "arm_types": list(ctx["arm_types"]),
        "precision": ctx["precision"],
        "precision_macro": f"{p.upper()}_SINGLE_PRECISION",
        "generator": "multiarm",
        "generator_version": __version__,
        "api_version": API_VERSION,
        "casadi_version": ca.__version__,
        "description_sha256": ctx["description_sha256"],
        "inputs": [dict(i) for i in ctx["inputs"]],
        "model_options": dict(ctx["model_options"]),
        "storage": "column-major",
        "files": {
            "header": f"{p}.h",
            "sources": [f"{p}.c"],
            "cmake": "CMakeLists.txt",
            **(embed.manifest_files() if ctx.get("runtime", False) else {}),
        },
        "work": dict(ctx["work"]),
        "work_step": dict(ctx["work_step"]),
        "functions": [s.as_dict(p) for s in ctx["specs"]],
        "sha256": dict(sorted(ctx["file_sha256"].items())),
        **({"templates": ctx["template_sha256"]} if ctx.get("template_sha256") else {}),
    }
    text = json.dumps(m, indent=2, ensure_ascii=True)
    # short lists of numbers on one line: "shape": [12, 1]
    text = re.sub(
        r"\[\s*(-?[\d.]+(?:,\s*-?[\d.]+)*)\s*\]",
        lambda mm: "[" + ", ".join(x.strip() for x in mm.group(1).split(",")) + "]",
        text,
    )
    return text + "\n"
