"""``multiarm generate``: the multi-arm model emitted as embeddable C99 (issue 4).

What is emitted for a system with prefix ``p`` (``P`` = upper case):

* ``p.h``: dimension macros (``P_R``, ``P_N``, ``P_N_ARM<i>``, the work sizes ``P_SZ_*``), the
  precision switch (``P_SINGLE_PRECISION`` selects ``typedef float/double p_real``, the suffix
  of numeric literals ``P_C(x)`` and the libm function family ``P_MATH(sin)`` = sin or sinf),
  the caller-owned work struct ``p_work`` and one documented typed function per quantity;
* ``p.c``: CasADi's code (its calling convention arg/res/iw/w underneath, every CasADi function
  ``static``), post-processed so that it is clean at ``-std=c99 -Wall -Wextra -Wpedantic
  -Werror -Wdouble-promotion``, followed by the typed wrappers;
* ``CMakeLists.txt`` (static library target ``p``), ``manifest.json``, ``README.md``.

Code sharing: the per-arm Functions (``ArmType.terms``, ``.kinematics``, ``.inverse``,
``.inverse_dls`` and the base-frame ``SymbolicArm`` Functions) are SX Functions built once per
arm *type*; every MX system Function calls them, and CasADi's code generator emits each called
Function once. The per-arm typed wrappers of arms of one type call the same kernel. So adding
an arm of an existing type adds only the O(r) glue of the MX graphs and wrappers.

Post-processing of CasADi's C (``clean_casadi_source``):

* the external-API boilerplate (checkout/release/incref/decref/n_in/n_out/default_in/name_in/
  name_out/sparsity_in/sparsity_out/work/work_bytes and the version functions) is removed; the
  work sizes it reported are read first and become header macros;
* every remaining function becomes ``static``; constants and helpers no longer referenced are
  dropped (an unused ``static const`` table fails ``-Wunused-const-variable``);
* parameters a function does not use get a ``(void)`` cast (``-Wextra``);
* CasADi's one-trip loops that copy one nonzero into a scalar become plain assignments (gcc's
  ``-Wmaybe-uninitialized`` cannot see through them at -O1 and above);
* libm calls become ``P_MATH(f)(...)`` and floating literals ``P_C(lit)``, so one source file
  compiles in float (sinf, 1.5f, no promotion) or double; a literal outside float's normal
  range (a 1e-300 division guard) becomes ``P_C2(lit, FLT_MIN or FLT_MAX)``;
* checks: no string literals, no mutable file-scope data, no heap or stdio.

Determinism: nothing time- or path-dependent is written; CasADi's output is a function of the
expression graphs, which are built in a fixed order.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
import textwrap
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from . import __version__

PRECISIONS = ("double", "float")

# libm functions CasADi can emit; each has a float sibling named with an "f" suffix (C99 7.12).
MATH_FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
                  "asinh", "acosh", "atanh", "exp", "expm1", "log", "log1p", "log10", "log2",
                  "sqrt", "cbrt", "pow", "fabs", "fmax", "fmin", "fmod", "floor", "ceil",
                  "round", "trunc", "erf", "erfc", "tgamma", "lgamma", "hypot", "copysign",
                  "remainder")
FORBIDDEN = ("malloc", "calloc", "realloc", "free", "printf", "fprintf", "sprintf", "snprintf",
             "puts", "fputs", "putchar", "stdio", "stdlib", "FILE", "stderr", "stdout")
_BOILERPLATE = re.compile(r"_(checkout|release|incref|decref|n_in|n_out|default_in|name_in|"
                          r"name_out|sparsity_in|sparsity_out|work|work_bytes)$")
_VERSION_FUNCS = re.compile(r"_casadi_(version|int_size|real_size)$")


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
        return {"name": self.name, "shape": [self.rows, self.cols], "size": self.size,
                "storage": "column-major", "meaning": self.meaning}


@dataclass
class Spec:
    """One typed C function ``<prefix>_<name>`` over the CasADi kernel ``kernel``."""

    name: str
    summary: str
    inputs: list[Arg]
    outputs: list[Arg]
    kernel: str                      # CasADi Function name (without prefix) it calls
    group: str = "system"            # "system" or "arm<i>"
    arm: int | None = None
    sizes: dict = field(default_factory=dict)

    def as_dict(self, prefix: str) -> dict:
        d = {"c_name": f"{prefix}_{self.name}", "group": self.group, "summary": self.summary,
             "inputs": [a.as_dict() for a in self.inputs],
             "outputs": [a.as_dict() for a in self.outputs],
             "kernel": f"{prefix}_{self.kernel}_casadi", "work": dict(self.sizes)}
        if self.arm is not None:
            d["arm"] = self.arm
        return d


_THETA = "joint positions theta of all arms, arm 0 first (rad or m)"
_DTHETA = "joint velocities dtheta/dt, same order as theta"
_SIGMA = ("arbitrary joint acceleration projected into the null space of J (ignored for "
          "six-joint arms)")
_DAMPING = ("damping lambda of the per-arm damped least-squares inverse "
            "J_i^T (J_i J_i^T + lambda^2 I)^-1")
_F_H = ("wrist wrenches [force; moment] of each hand on the object, hand-frame axes, at the "
        "hand origin, arm 0 first")
_SDOT_A = "object acceleration [a_a; alpha_a] (world frame)"
_Z = ("z = [p_a; log(R_a); p_b1 - p_a; log(R_b1 R_a^T); ...] over the first r-1 arms (world "
      "frame)")
_R_A = "object orientation R_a (one Karcher-mean step over the arms' estimates)"
_H = ("h = [f_e; f_r]: f_e = D_e^-1 (f_a - M_a sdot_a - N_a), the wrench of the object on "
      "the environment at O_e; f_r,i = f_bi - f_br (i < r)")
_X_P = "motion-loop acceleration x_p (6r), e.g. Psi [K_p e_z + K_d e_u + du_d]"
_X_F = "force-loop term x_f (6r), e.g. Psi_bar [K_f e_h + K_i int e_h + K_v e_u + h_d]"

# name -> (summary, {argument name: meaning}); shapes come from the CasADi Functions.
SYSTEM_DOCS: dict[str, tuple[str, dict[str, str]]] = {
    "z": ("generalised position z = [p_a; phi_a; p_r] of the object and the internal position "
          "differences", {"theta": _THETA, "z": _Z, "R_a": _R_A,
                          "p_a": "object centre O_a in the world frame"}),
    "u": ("generalised velocity u = [s_a; s_r] = J(theta) dtheta",
          {"theta": _THETA, "dtheta": _DTHETA,
           "u": "u = [v_a; w_a; s_b1 - s_a; ...] (world frame)"}),
    "J": ("multi-arm Jacobian J = U^T D_h^-T J_h (u = J dtheta)",
          {"theta": _THETA, "J": "J(theta)"}),
    "Jdot_qdot": ("acceleration bias Jdot dtheta (du/dt = J theta_ddot + Jdot dtheta), "
                  "including the rotation of the virtual sticks",
                  {"theta": _THETA, "dtheta": _DTHETA,
                   "Jdot_qdot": "Jdot(theta, dtheta) dtheta"}),
    "Jpinv": ("right inverse J^+ of J (J^-1 for six-joint arms), built per arm",
              {"theta": _THETA, "Jpinv": "J^+(theta)"}),
    "Jpinv_dls": ("damped least-squares inverse of J, built per arm",
                  {"theta": _THETA, "damping": _DAMPING,
                   "Jpinv": "J^+ with each J_i^+ replaced by J_i^T (J_i J_i^T + lambda^2 I)^-1"}),
    "D_h": ("stick matrix D_h = blockdiag(D(l_hi)), D(l) = [I 0; -[l]x I]",
            {"theta": _THETA, "D_h": "D_h(theta); f_bi = D(l_hi) f_hi"}),
    "D_e": ("contact stick matrix D_e = D(l_e), l_e from O_e to O_a",
            {"theta": _THETA, "D_e": "D_e(theta)"}),
    "J_e": ("J_e = blockdiag(D_e, I_6(r-1)), which maps h to [f_a; f_r] terms of (6)",
            {"theta": _THETA, "J_e": "J_e(theta)"}),
    "M_a": ("object inertia in generalised coordinates M'_a = blockdiag(M_a, 0), "
            "M_a = diag(m I3, R_a I_body R_a^T)", {"theta": _THETA, "M_a": "M'_a(theta)"}),
    "N_a": ("object bias N'_a = [N_a; 0], N_a = [-m g; w_a x (I_a w_a)]",
            {"theta": _THETA, "dtheta": _DTHETA, "N_a": "N'_a(theta, dtheta)"}),
    "H": ("system inertia H = D J^+ + J^T M'_a of equation (6), H du/dt + L = tau - J^T J_e h",
          {"theta": _THETA, "H": "H(theta)"}),
    "L": ("system bias L = E - D J^+ Jdot dtheta + D (I - J^+ J) sigma + J^T N'_a of (6)",
          {"theta": _THETA, "dtheta": _DTHETA, "sigma": _SIGMA, "L": "L(theta, dtheta, sigma)"}),
    "L_dls": ("system bias L with the damped least-squares inverse in place of J^+",
              {"theta": _THETA, "dtheta": _DTHETA, "sigma": _SIGMA, "damping": _DAMPING,
               "L": "L(theta, dtheta, sigma) with the damped inverse"}),
    "sensor": ("wrist wrenches to the generalised force h = [f_e; f_r] and the resultant f_a",
               {"theta": _THETA, "dtheta": _DTHETA, "f_h": _F_H, "sdot_a": _SDOT_A, "h": _H,
                "f_a": "resultant wrench of the hands on the object at O_a (world frame)"}),
    "Psi": ("selection matrices in the world frame, Psi = diag(A_e S_e A_e^T, A_a S_i A_a^T), "
            "Psi_bar = I - Psi",
            {"R_e": "contact-frame orientation R_e (world frame)",
             "R_a": "object orientation R_a (world frame)",
             "Psi": "Psi (position-controlled directions)",
             "Psi_bar": "I - Psi (force-controlled directions)"}),
    "arm_terms": ("the per-arm terms of all arms, stacked, world frame",
                  {"theta": _THETA, "dtheta": _DTHETA, "p_h": "hand origins O_hi",
                   "J_h": "J_h = blockdiag(J_i), world-aligned [v; w] at O_hi",
                   "Jdqd_h": "[Jdot_i dtheta_i], world-aligned, stacked",
                   "D": "D = blockdiag(D_i)", "E": "E = [E_1; ...; E_r]"}),
    "control": ("the three torques of the control law (7) as products (H and J never formed): "
                "tau_p = H x_p, tau_f = J^T J_e x_f, tau_m = L",
                {"theta": _THETA, "dtheta": _DTHETA, "sigma": _SIGMA, "x_p": _X_P,
                 "x_f": _X_F, "tau_p": "H x_p", "tau_f": "J^T J_e x_f",
                 "tau_m": "L(theta, dtheta, sigma)"}),
    "control_dls": ("control with the damped least-squares inverse in place of J^+",
                    {"theta": _THETA, "dtheta": _DTHETA, "sigma": _SIGMA, "x_p": _X_P,
                     "x_f": _X_F, "damping": _DAMPING, "tau_p": "H x_p (damped inverse)",
                     "tau_f": "J^T J_e x_f", "tau_m": "L (damped inverse)"}),
    "measure": ("what a controller measures in one pass: z, R_a, u, h and each arm's "
                "manipulability", {"theta": _THETA, "dtheta": _DTHETA, "f_h": _F_H,
                                   "sdot_a": _SDOT_A, "z": _Z, "R_a": _R_A,
                                   "u": "u = J dtheta", "h": _H,
                                   "w": "manipulability sqrt(det(J_i J_i^T)) of each arm"}),
}

ARM_KERNELS = ("fk", "jacobian", "jdot_qdot", "mass_matrix", "bias", "bundle")


def _arm_docs(i: int) -> dict[str, tuple[str, dict[str, str]]]:
    frame = f"arm {i}'s base frame"
    m = {"q": f"joint positions of arm {i} (rad or m)", "qd": f"joint velocities of arm {i}",
         "T": f"hand pose, homogeneous 4x4, in {frame}",
         "J": f"geometric Jacobian J_i of the hand origin, [v; w] in {frame} axes",
         "Jdqd": "Jdot_i qd: classical acceleration [a; alpha] of the hand origin at zero "
                 f"joint acceleration, {frame} axes",
         "D": "joint-space inertia D_i (with rotor inertia)",
         "E": "E_i: Coriolis, centrifugal and gravity torques (the system's gravity seen in "
              f"{frame})"}
    summaries = {"fk": "hand pose", "jacobian": "hand Jacobian J_i",
                 "jdot_qdot": "acceleration bias Jdot_i qd", "mass_matrix": "inertia D_i",
                 "bias": "bias torques E_i",
                 "bundle": "hand pose, J_i, Jdot_i qd, D_i and E_i in one pass"}
    return {k: (f"arm {i}: {summaries[k]} (base frame)", m) for k in ARM_KERNELS}


C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while work".split())


def _c_name(name: str) -> str:
    """An argument name usable as a C parameter beside ``work``."""
    if not (name.isascii() and name.isidentifier()):
        raise ValueError(f"argument name {name!r} is not a C identifier")
    return name + "_" if name in C_KEYWORDS else name


def _spec_from_function(name: str, f: ca.Function, docs: tuple[str, dict[str, str]] | None,
                        kernel: str, group: str = "system", arm: int | None = None) -> Spec:
    summary, meanings = docs or (f"see SymbolicSystem.{name} in generator/symbolic_system.py",
                                 {})

    def args(names, shape):
        return [Arg(_c_name(nm), *shape(k), meanings.get(nm, f"{nm} of the CasADi Function "
                                                              f"{name}"))
                for k, nm in enumerate(names)]
    return Spec(name, summary, args(f.name_in(), f.size_in), args(f.name_out(), f.size_out),
                kernel, group, arm)


def build_specs(model, funcs: dict[str, ca.Function]) -> list[Spec]:
    """The typed C functions: every system Function, then per arm its base-frame Functions
    (calling the kernel of its type)."""
    specs = [_spec_from_function(name, funcs[name], SYSTEM_DOCS.get(name), name)
             for name in model.FUNCTIONS]
    for i, at in enumerate(model.arm_type):
        docs = _arm_docs(i)
        for k in ARM_KERNELS:
            specs.append(_spec_from_function(f"arm{i}_{k}", funcs[f"{at.name}_{k}"], docs[k],
                                             f"{at.name}_{k}", group=f"arm{i}", arm=i))
    return specs


# =============================================================================================
# CasADi emission
# =============================================================================================

def _renamed(f: ca.Function, name: str) -> ca.Function:
    """The same graph under ``name`` with every output dense (typed wrappers write full
    column-major arrays); MX graphs are inlined, so calls to per-arm Functions stay calls."""
    if f.is_a("MXFunction"):
        ins = f.mx_in()
    else:
        ins = f.sx_in()
    outs = [ca.densify(o) for o in f.call(ins, True, False)]
    return ca.Function(name, ins, outs, f.name_in(), f.name_out())


def kernels(model, prefix: str) -> list[tuple[str, ca.Function]]:
    """(kernel name without prefix, renamed CasADi Function) in emission order."""
    out = []
    for name in model.FUNCTIONS:
        out.append((name, _renamed(getattr(model, name), f"{prefix}_{name}_casadi")))
    seen = []
    for at in model.arm_type:
        if at in seen:
            continue
        seen.append(at)
        for k in ARM_KERNELS:
            out.append((f"{at.name}_{k}",
                        _renamed(getattr(at.model, k), f"{prefix}_{at.name}_{k}_casadi")))
    return out


def emit_casadi(funcs: list[tuple[str, ca.Function]], prefix: str) -> str:
    """CasADi's C for ``funcs`` in one translation unit (not yet cleaned)."""
    cg = ca.CodeGenerator(f"{prefix}_raw.c", {
        "casadi_real": f"{prefix}_real", "casadi_int": "int", "prefix": f"{prefix}_cs",
        "with_header": False, "with_export": False, "verbose": False, "include_math": False,
        "with_mem": False})
    for _, f in funcs:
        cg.add(f)
    return cg.dump()


# =============================================================================================
# Post-processing
# =============================================================================================

@dataclass
class _Chunk:
    kind: str            # "pp", "comment", "func", "data", "blank"
    text: str
    name: str = ""


_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_FUNC_HEAD = re.compile(r"^(?:static\s+)?(?:const\s+)?[A-Za-z_][\w\s\*]*?\b([A-Za-z_]\w*)\s*\(")
_DATA_HEAD = re.compile(r"^static\s+const\s+[\w\s\*]+?\b([A-Za-z_]\w*)\s*\[")


def _chunks(src: str) -> list[_Chunk]:
    lines = src.split("\n")
    out: list[_Chunk] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            out.append(_Chunk("blank", line))
            i += 1
            continue
        if line.lstrip().startswith("#"):
            text = [line]
            while text[-1].endswith("\\"):
                i += 1
                text.append(lines[i])
            out.append(_Chunk("pp", "\n".join(text)))
            i += 1
            continue
        if line.lstrip().startswith("/*") and "*/" in line:
            out.append(_Chunk("comment", line))
            i += 1
            continue
        if line.startswith("/*"):
            text = [line]
            while "*/" not in text[-1]:
                i += 1
                text.append(lines[i])
            out.append(_Chunk("comment", "\n".join(text)))
            i += 1
            continue
        # a declaration or definition: until braces balance and it ends with } or ;
        text, depth = [], 0
        while True:
            cur = lines[i]
            text.append(cur)
            code = _COMMENT.sub("", cur) if not cur.startswith("#") else ""
            depth += code.count("{") - code.count("}")
            i += 1
            stripped = code.rstrip()
            if depth == 0 and (stripped.endswith("}") or stripped.endswith(";")):
                break
            if i >= len(lines):
                raise ValueError(f"unbalanced C chunk starting {text[0]!r}")
        body = "\n".join(text)
        m = _DATA_HEAD.match(body)
        if m and "(" not in body.split("=")[0]:
            out.append(_Chunk("data", body, m.group(1)))
            continue
        m = _FUNC_HEAD.match(body)
        if m and "{" in body:
            out.append(_Chunk("func", body, m.group(1)))
            continue
        raise ValueError(f"unexpected top-level C: {body[:80]!r}")
    return out


def _identifiers(text: str) -> set[str]:
    return set(re.findall(r"[A-Za-z_]\w*", _COMMENT.sub("", text)))


def _work_sizes(chunk: _Chunk) -> dict:
    sizes = {}
    for key in ("arg", "res", "iw", "w"):
        m = re.search(rf"if \(sz_{key}\) \*sz_{key} = (\d+);", chunk.text)
        sizes[f"sz_{key}"] = int(m.group(1))
    return sizes


def _signature_params(text: str) -> tuple[list[str], int]:
    """Parameter names of a function definition and the index of its opening body brace."""
    start = text.index("(")
    depth, k = 0, start
    while True:
        if text[k] == "(":
            depth += 1
        elif text[k] == ")":
            depth -= 1
            if depth == 0:
                break
        k += 1
    params = text[start + 1:k]
    brace = text.index("{", k)
    names = []
    for p in params.split(","):
        p = p.strip()
        if p and p != "void":
            names.append(re.findall(r"[A-Za-z_]\w*", p)[-1])
    return names, brace


_DECL = re.compile(r"^\s+(?:const\s+)?(?:casadi_real|casadi_int|int)\b[^=;(]*(?:=[^;(]*)?;\s*$")


def _void_unused(text: str) -> str:
    """Insert ``(void)p;`` for the parameters a function body never uses, after its leading
    declarations (so the body stays declarations-first)."""
    names, brace = _signature_params(text)
    body = text[brace + 1:]
    used = _identifiers(body)
    unused = [p for p in names if p not in used]
    if not unused:
        return text
    head, rest = text[:brace + 1], body
    if not rest.startswith("\n"):     # one-line body: "{ return x*x;}"
        casts = " ".join(f"(void){p};" for p in unused)
        return f"{head} {casts}{rest}"
    lines = rest.split("\n")
    k = 1
    while k < len(lines) and _DECL.match(_COMMENT.sub("", lines[k])):
        k += 1
    casts = [f"  (void){p};" for p in unused]
    return head + "\n".join(lines[:k] + casts + lines[k:])


_MATH_CALL = re.compile(r"(?<![\w.])(" + "|".join(MATH_FUNCTIONS) + r")(?=\s*\()")
_FLOAT_LIT = re.compile(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)"
                        r"(?![\w.])")


_SCALAR_COPY = re.compile(r"for \(rr=\(&(\w+)\), cs=(\w+)(?:\+(\d+))?; cs!=\2(?:\+(\d+))?; "
                          r"cs\+=(\d+)\) \*rr\+\+ = \*cs;")


def _scalar_copies(code: str) -> str:
    """CasADi copies one nonzero into a scalar with a one-trip loop, ``for (rr=(&w46),
    cs=w16+3; cs!=w16+4; cs+=1) *rr++ = *cs;``, which gcc's -Wmaybe-uninitialized cannot see
    through; write it as the assignment ``w46 = w16[3];`` it is."""
    def repl(m):
        start, end, step = int(m.group(3) or 0), int(m.group(4) or 0), int(m.group(5))
        if end - start != step:
            raise ValueError(f"scalar copy of more than one element: {m.group(0)}")
        return f"{m.group(1)} = {m.group(2)}[{start}];"
    return _SCALAR_COPY.sub(repl, code)


def _precision_neutral(code: str, macro: str) -> str:
    """libm calls through ``<PREFIX>_MATH`` and floating literals through ``<PREFIX>_C``,
    outside comments."""
    parts = re.split(r"(/\*.*?\*/)", code, flags=re.S)
    for k in range(0, len(parts), 2):
        p = _MATH_CALL.sub(lambda m: f"{macro}_MATH({m.group(1)})", parts[k])
        parts[k] = _FLOAT_LIT.sub(lambda m: _literal(m.group(1), macro), p)
    return "".join(parts)


FLT_MIN, FLT_MAX = 1.17549435e-38, 3.40282347e+38


def _literal(text: str, macro: str) -> str:
    """``<P>_C(x)``; a magnitude outside float's normal range (e.g. a 1e-300 guard) becomes
    ``<P>_C2(x, y)`` with y the nearest normal float (FLT_MIN or FLT_MAX), used in float."""
    v = float(text)
    if v == 0 or FLT_MIN <= v <= FLT_MAX:
        return f"{macro}_C({text})"
    return f"{macro}_C2({text}, {'1.17549435e-38' if v < FLT_MIN else '3.40282347e+38'})"


@dataclass
class CleanSource:
    code: str                  # the cleaned CasADi part of <prefix>.c
    sizes: dict                # kernel Function name -> {"sz_arg": ..., ...}
    helpers: list[str]         # names of the CasADi runtime helpers kept


def clean_casadi_source(src: str, prefix: str, entries: list[str]) -> CleanSource:
    """Post-process CasADi's C (see the module docstring). ``entries`` are the CasADi
    Function names the typed wrappers call."""
    macro = prefix.upper()
    chunks = _chunks(src)
    funcs = {c.name: c for c in chunks if c.kind == "func"}
    sizes = {}
    for e in entries:
        if e not in funcs:
            raise ValueError(f"CasADi emitted no function {e!r}")
        sizes[e] = _work_sizes(funcs[f"{e}_work"])
    # shorthand macros: casadi_xxx -> CASADI_PREFIX(xxx)
    shorthand = {}
    kept: list[_Chunk] = []
    pending_comment: list[_Chunk] = []
    started = False
    for c in chunks:
        if c.kind == "pp":
            m = re.match(r"#define (casadi_\w+) CASADI_PREFIX\((\w+)\)$", c.text)
            if m:
                shorthand[m.group(1)] = c.text
            elif c.text.startswith("#define CASADI_CAST"):
                kept.append(_Chunk("data", c.text, "CASADI_CAST"))
            continue            # every other directive is CasADi's preamble; ours replaces it
        if c.kind == "comment":
            if started:
                pending_comment.append(c)
            continue
        if c.kind == "blank":
            continue
        started = True
        if c.kind == "func" and (_BOILERPLATE.search(c.name) or _VERSION_FUNCS.search(c.name)):
            pending_comment = []
            continue
        kept.extend(pending_comment)
        pending_comment = []
        kept.append(c)
    # dead-code elimination from the entries
    names = {c.name: c for c in kept if c.kind in ("func", "data")}
    refs = {n: _identifiers(c.text) - {n} for n, c in names.items()}
    live, todo = set(), list(entries)
    while todo:
        n = todo.pop()
        if n in live:
            continue
        live.add(n)
        todo.extend(x for x in refs[n] if x in names and x not in live)
    out, helpers = [], []
    comment: _Chunk | None = None
    for c in kept:
        if c.kind == "comment":
            comment = c
            continue
        if c.name not in live:
            comment = None
            continue
        text = c.text
        if c.kind == "func":
            if not text.startswith("static "):
                text = "static " + text
            text = _void_unused(text)
            if c.name.startswith("casadi_") and not re.match(r"casadi_f\d+$", c.name):
                helpers.append(c.name)
        elif not (text.startswith("static const ") or c.name == "CASADI_CAST"):
            raise ValueError(f"mutable file-scope data in CasADi output: {text[:60]!r}")
        if comment is not None:
            out.append(comment.text)
            comment = None
        out.append(text)
        out.append("")
    body = "\n".join(out)
    used = _identifiers(body)
    defines = [shorthand[k] for k in sorted(shorthand) if k in used]
    code = "\n".join(defines) + "\n\n" + body
    code = _precision_neutral(_scalar_copies(code), macro)
    _check_clean(code)
    return CleanSource(code=code, sizes=sizes, helpers=helpers)


def _check_clean(code: str) -> None:
    bare = _COMMENT.sub("", code)
    if '"' in bare:
        raise ValueError("string literal left in the generated C")
    ids = _identifiers(bare)
    bad = sorted(ids & set(FORBIDDEN))
    if bad:
        raise ValueError(f"forbidden identifiers in the generated C: {bad}")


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
    return (f"{a.rows} x {a.cols} matrix, column-major: element (i, j) at "
            f"[i + {a.rows}*j]")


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


def _prototype(prefix: str, s: Spec, tail: str = "") -> str:
    real = f"{prefix}_real"
    params = [f"const {real} {a.name}[{a.size}]" for a in s.inputs]
    params += [f"{real} {a.name}[{a.size}]" for a in s.outputs]
    params.append(f"{prefix}_work *work")
    return _wrap_call(f"int {prefix}_{s.name}", params, tail)


def _comment_lines(text: str, first: str, rest: str, width: int = 100) -> list[str]:
    return textwrap.wrap(_c_comment_text(text), width=width, initial_indent=first,
                         subsequent_indent=rest, break_on_hyphens=False)


def _doc(prefix: str, s: Spec) -> str:
    lines = ["/**"] + _comment_lines(f"{prefix}_{s.name}: {s.summary}.", " * ", " *   ")
    for kind, args in (("in ", s.inputs), ("out", s.outputs)):
        for a in args:
            lines += _comment_lines(f"{kind} {a.name} [{_dims(a)}]: {a.meaning}; "
                                    f"{_storage_note(a)}.", " * ", " *       ")
    lines.append(f" * Returns 0. work: scratch ({prefix}_work).")
    lines.append(" */")
    return "\n".join(lines)


def _initializer(values, macro: str) -> str:
    """A C initialiser list of literals wrapped in the precision macro, ±inf as ±1e9."""
    vals = [float(np.clip(v, -1e9, 1e9)) for v in values]
    return "{" + ", ".join(f"{macro}({v!r})" for v in vals) + "}"


def render_header(ctx: dict) -> str:
    p, P = ctx["prefix"], ctx["prefix"].upper()
    default = 1 if ctx["precision"] == "float" else 0
    arm_macros = "\n".join(f"#define {P}_N_ARM{i} {ni}" for i, ni in enumerate(ctx["joints"]))
    offs = np.cumsum([0] + list(ctx["joints"]))
    off_macros = "\n".join(f"#define {P}_OFFSET_ARM{i} {int(offs[i])}"
                           for i in range(len(ctx["joints"])))
    sz = ctx["work"]
    groups = []
    current = None
    for s in ctx["specs"]:
        if s.group != current:
            current = s.group
            if s.group == "system":
                groups.append("/* ---- system functions -------------------------------------"
                              "------------- */")
            else:
                groups.append(f"/* ---- arm {s.arm} (type {ctx['arm_types'][s.arm]}, "
                              f"{ctx['joints'][s.arm]} joints) -------------------------------"
                              "--- */")
        groups.append(_doc(p, s))
        groups.append(_prototype(p, s, ";") + "\n")
    api = "\n".join(groups)
    intro = [f'{p}.h: C API of the multi-arm model of system "{ctx["system"]}". Generated by '
             f'multiarm {__version__} (`multiarm generate`) with CasADi {ca.__version__}; do '
             'not edit. See README.md and manifest.json in this folder.']
    conventions = [
        f"Every function is  int {p}_<name>(inputs..., outputs..., {p}_work *work)  and "
        "returns 0.",
        f"Arrays are plain {p}_real arrays; matrices are stored column-major (element (i, j) of "
        "an m x n matrix at [i + m*j]); sizes are given in each prototype.",
        "An output pointer may be NULL (that output is not written); an input pointer may be "
        "NULL (read as zeros). Inputs and outputs must not overlap.",
        "work is caller-owned scratch (no heap, no global state): one per concurrent caller; "
        "it needs no initialisation and carries nothing between calls.",
        "World frame Sigma0 unless said otherwise; wrenches [force; moment], twists [v; w]."]
    top = _comment_lines(intro[0], "/* ", " * ") + [" *", " * Conventions"]
    for c in conventions:
        top += _comment_lines(c, " * - ", " *   ")
    top.append(" */")
    prec = _comment_lines(f"{P}_SINGLE_PRECISION = 1 selects float (calls sinf, cosf, sqrtf, "
                          f"...), 0 double. Define it on the command line "
                          f"(-D{P}_SINGLE_PRECISION=1) for the library AND its users.",
                          " * ", " * ")
    prec[-1] += " */"
    top_text = "\n".join(top)
    prec_text = "\n".join(prec)
    return f"""{top_text}
#ifndef {P}_H
#define {P}_H

#ifdef __cplusplus
extern "C" {{
#endif

/* ---- precision: the one switch ---------------------------------------------------------
{prec_text}
#ifndef {P}_SINGLE_PRECISION
#define {P}_SINGLE_PRECISION {default} /* generated with --precision {ctx['precision']} */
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

/* ---- dimensions ------------------------------------------------------------------------ */
#define {P}_R {ctx['r']} /* number of arms */
#define {P}_N {ctx['n']} /* joints in all; theta holds arm 0's joints first */
{arm_macros}
{off_macros}
#define {P}_NU {6 * ctx['r']} /* size of z, u, h: 6 r */
/* Joint limits of the arm descriptions (rad or m; +-1e9 where unlimited), as initialisers:
 *   static const {p}_real lo[{P}_N] = {P}_JOINT_LOWER; */
#define {P}_JOINT_LOWER {_initializer(ctx['lower'], P + '_C')}
#define {P}_JOINT_UPPER {_initializer(ctx['upper'], P + '_C')}

/* ---- work sizes (maxima over all functions below) -------------------------------------- */
#define {P}_SZ_ARG {sz['sz_arg']}
#define {P}_SZ_RES {sz['sz_res']}
#define {P}_SZ_IW {sz['sz_iw']}
#define {P}_SZ_W {sz['sz_w']}

/* Scratch of one call: pointer slots for CasADi's arg/res and its integer and real work. */
typedef struct {p}_work {{
  const {p}_real *arg[{P}_SZ_ARG];
  {p}_real *res[{P}_SZ_RES];
  int iw[{f"{P}_SZ_IW" if sz['sz_iw'] else 1}];
  {p}_real w[{f"{P}_SZ_W" if sz['sz_w'] else 1}];
}} {p}_work;

{api}
#ifdef __cplusplus
}}
#endif

#endif /* {P}_H */
"""


def _wrapper(prefix: str, s: Spec) -> str:
    body = [_prototype(prefix, s, " {")]
    for k, a in enumerate(s.inputs):
        body.append(f"  work->arg[{k}] = {a.name};")
    for k, a in enumerate(s.outputs):
        body.append(f"  work->res[{k}] = {a.name};")
    body.append(f"  return {prefix}_{s.kernel}_casadi(work->arg, work->res, work->iw, work->w, "
                f"0);")
    body.append("}")
    return "\n".join(body)


def render_source(ctx: dict, clean: CleanSource) -> str:
    p = ctx["prefix"]
    wrappers = "\n\n".join(_wrapper(p, s) for s in ctx["specs"])
    return f"""/* {p}.c: the multi-arm model of system "{ctx['system']}" (see {p}.h).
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


CMAKE_TEMPLATE = """# Static library of the generated multi-arm model "{system}" (multiarm {version}).
# Use:  add_subdirectory({prefix})  then  target_link_libraries(app PRIVATE {prefix})
# Precision: -D{P}_SINGLE_PRECISION=ON|OFF (default {default_onoff}, from --precision {precision}).
cmake_minimum_required(VERSION 3.13)
project({prefix} LANGUAGES C)

option({P}_SINGLE_PRECISION "Build {prefix} in single precision (float)" {default_onoff})

add_library({prefix} STATIC {prefix}.c)
target_include_directories({prefix} PUBLIC ${{CMAKE_CURRENT_SOURCE_DIR}})
set_target_properties({prefix} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
                      C_EXTENSIONS OFF)
if({P}_SINGLE_PRECISION)
  target_compile_definitions({prefix} PUBLIC {P}_SINGLE_PRECISION=1)
else()
  target_compile_definitions({prefix} PUBLIC {P}_SINGLE_PRECISION=0)
endif()
if(NOT MSVC)
  target_link_libraries({prefix} PUBLIC m)
endif()
"""


README_TEMPLATE = """# `{prefix}`: generated C for the multi-arm system `{system}`

Generated by `multiarm generate` (multiarm {version}, CasADi {casadi}); do not edit, regenerate.
r = {r} arms, n = {n} joints ({joints}), default precision **{precision}**.

## Build

* Plain: compile `{prefix}.c` with any C99 compiler and link libm
  (`cc -std=c99 -O2 -c {prefix}.c`). Only `<math.h>` is used: no heap, no stdio, no global
  state. With `-ffunction-sections -Wl,--gc-sections` unused functions drop out.
* CMake: `add_subdirectory({prefix})` and `target_link_libraries(app PRIVATE {prefix})`.
* Precision: `-D{P}_SINGLE_PRECISION=1` (float: calls `sinf`, `cosf`, ...) or `=0` (double);
  the default is {default}. The same value must be seen by the library and by its users
  (CMake option `{P}_SINGLE_PRECISION` does this).

## Calling

```c
#include "{prefix}.h"

static {prefix}_work work;            /* caller-owned scratch, one per concurrent caller */
{prefix}_real theta[{P}_N], dtheta[{P}_N], sigma[{P}_N] = {{0}};
{prefix}_real H[{P}_N * {P}_NU], L[{P}_N];
/* ... fill theta, dtheta ... */
{prefix}_H(theta, H, &work);            /* H is N x 6r, column-major: H[i + N*j] */
{prefix}_L(theta, dtheta, sigma, L, &work);
```

Every function has the form `int {prefix}_<name>(inputs..., outputs..., {prefix}_work *work)`,
returns 0, reads and writes plain `{prefix}_real` arrays, matrices column-major. Outputs may
be NULL (not written), inputs NULL read as zeros; inputs and outputs must not overlap.
`manifest.json` lists every function with its inputs and outputs (names, shapes, storage,
meaning) and the work sizes.

## Functions

| function | inputs | outputs | meaning |
|---|---|---|---|
{table}

Per-arm functions (`{prefix}_arm<i>_*`) work in arm i's base frame, with the gravity of the
system expressed in that frame; arms of one type share one kernel. System functions work in the
world frame Σ0 (see MODEL.md of the project for the equations).
"""


def _table_row(prefix: str, s: Spec) -> str:
    ins = ", ".join(f"`{a.name}` {_dims(a)}" for a in s.inputs)
    outs = ", ".join(f"`{a.name}` {_dims(a)}" for a in s.outputs)
    return f"| `{prefix}_{s.name}` | {ins} | {outs} | {s.summary} |"


def render_readme(ctx: dict) -> str:
    p = ctx["prefix"]
    return README_TEMPLATE.format(
        prefix=p, P=p.upper(), system=ctx["system"], version=__version__, casadi=ca.__version__,
        r=ctx["r"], n=ctx["n"], joints=", ".join(f"arm {i}: {ni}" for i, ni in
                                                   enumerate(ctx["joints"])),
        precision=ctx["precision"], default=1 if ctx["precision"] == "float" else 0,
        table="\n".join(_table_row(p, s) for s in ctx["specs"]))


def render_cmake(ctx: dict) -> str:
    p = ctx["prefix"]
    return CMAKE_TEMPLATE.format(prefix=p, P=p.upper(), system=ctx["system"], version=__version__,
                                 precision=ctx["precision"],
                                 default_onoff="ON" if ctx["precision"] == "float" else "OFF")


def render_manifest(ctx: dict) -> str:
    p = ctx["prefix"]
    m = {
        "system": ctx["system"],
        "prefix": p,
        "r": ctx["r"],
        "n": ctx["n"],
        "joints_per_arm": list(ctx["joints"]),
        "arm_types": list(ctx["arm_types"]),
        "precision": ctx["precision"],
        "precision_macro": f"{p.upper()}_SINGLE_PRECISION",
        "generator": "multiarm", "generator_version": __version__,
        "casadi_version": ca.__version__,
        "description": ctx["description"],
        "model_options": ctx["model_options"],
        "storage": "column-major",
        "files": {"header": f"{p}.h", "sources": [f"{p}.c"], "cmake": "CMakeLists.txt"},
        "work": dict(ctx["work"]),
        "functions": [s.as_dict(p) for s in ctx["specs"]],
    }
    text = json.dumps(m, indent=2, ensure_ascii=True)
    # short lists of numbers on one line: "shape": [12, 1]
    text = re.sub(r"\[\s*(-?[\d.]+(?:,\s*-?[\d.]+)*)\s*\]",
                  lambda mm: "[" + ", ".join(x.strip() for x in mm.group(1).split(",")) + "]",
                  text)
    return text + "\n"


# =============================================================================================
# Driver
# =============================================================================================

def description_source(name_or_path: str) -> tuple[str, str]:
    """(label, text) of a system preset or TOML file; the label has no absolute path."""
    from .system import system_presets
    name = str(name_or_path)
    if name in system_presets():
        text = (resources.files("generator.presets.systems") / f"{name}.toml").read_text(
            encoding="utf-8")
        return f"preset {name}", text
    p = Path(name)
    return f"file {p.name}", p.read_text(encoding="utf-8")


def _progress(msg: str, quiet: bool) -> None:
    if not quiet:
        print(f"multiarm generate: {msg}", file=sys.stderr, flush=True)


def _check_prefix(prefix: str) -> None:
    if not (prefix.isascii() and prefix.isidentifier()) or prefix.startswith("_"):
        raise ValueError(f"prefix {prefix!r} must be a C identifier not starting with '_'")


@dataclass
class GenerationResult:
    out_dir: Path
    files: dict             # file name -> text
    timings: dict           # stage -> seconds


def generate_system(system, out_dir: str | Path | None, prefix: str | None = None,
                    precision: str = "double", description: dict | None = None,
                    options=None, quiet: bool = True) -> GenerationResult:
    """Emit the C folder for ``system`` (a SystemDescription). ``out_dir`` None renders
    without writing. ``description`` is the manifest's record of the input file."""
    from .symbolic_system import SymbolicSystem, SystemModelOptions
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}")
    prefix = prefix or system.name
    _check_prefix(prefix)
    options = options or SystemModelOptions()
    timings = {}
    t0 = time.perf_counter()
    _progress(f"[1/4] symbolic model of {system.name} (r = {system.r}, n = {system.n})", quiet)
    model = SymbolicSystem(system, options)
    timings["model_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    _progress(f"[2/4] CasADi code generation: {len(model.FUNCTIONS)} system functions, "
              f"{len(model.types)} arm type(s) x {len(ARM_KERNELS)} per-arm kernels", quiet)
    funcs = kernels(model, prefix)
    raw = emit_casadi(funcs, prefix)
    timings["casadi_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    _progress(f"[3/4] post-processing {len(raw) // 1024} kB of C", quiet)
    entries = [f.name() for _, f in funcs]
    clean = clean_casadi_source(raw, prefix, entries)
    specs = build_specs(model, dict(funcs))
    undocumented = [n for n in model.FUNCTIONS if n not in SYSTEM_DOCS]
    if undocumented:
        _progress(f"note: no documentation table entry for {undocumented}", quiet)
    for s in specs:
        s.sizes = clean.sizes[f"{prefix}_{s.kernel}_casadi"]
    work = {k: max(s.sizes[k] for s in specs) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    ctx = {"prefix": prefix, "system": system.name, "r": system.r, "n": system.n,
           "joints": system.joint_counts, "arm_types": [at.name for at in model.arm_type],
           "lower": np.concatenate([m.arm.lower for m in system.arms]),
           "upper": np.concatenate([m.arm.upper for m in system.arms]),
           "precision": precision, "specs": specs, "work": work,
           "description": description or {"source": "memory", "sha256": None},
           "model_options": {"rotors": options.rotors, "friction": options.friction,
                             "smooth_width": options.smooth_width}}
    files = {f"{prefix}.h": render_header(ctx), f"{prefix}.c": render_source(ctx, clean),
             "CMakeLists.txt": render_cmake(ctx), "manifest.json": render_manifest(ctx),
             "README.md": render_readme(ctx)}
    timings["render_s"] = time.perf_counter() - t2
    if out_dir is not None:
        out = Path(out_dir)
        _progress(f"[4/4] writing {len(files)} files to {out}", quiet)
        out.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            (out / name).write_bytes(text.encode("utf-8"))
    timings["total_s"] = time.perf_counter() - t0
    return GenerationResult(Path(out_dir) if out_dir is not None else None, files, timings)


def generate(system_name_or_path: str, out_dir: str | Path | None = None,
             prefix: str | None = None, precision: str = "double",
             quiet: bool = True) -> GenerationResult:
    """Load a system (preset or TOML path) and emit its C folder (default generated/<name>)."""
    from .system import load_system
    system = load_system(system_name_or_path)
    label, text = description_source(system_name_or_path)
    desc = {"source": label, "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest()}
    if out_dir is None:
        out_dir = Path("generated") / system.name
    return generate_system(system, out_dir, prefix, precision, desc, quiet=quiet)


# ---- CLI ------------------------------------------------------------------------------------

def _cmd_generate(args) -> int:
    try:
        res = generate(args.system, args.output, args.prefix, args.precision, quiet=args.quiet)
    except ValueError as exc:
        from .fields import DescriptionError
        if isinstance(exc, DescriptionError):
            raise
        print(f"multiarm: error: {exc}", file=sys.stderr)
        return 2
    t = res.timings
    _progress(f"done in {t['total_s']:.1f} s (model {t['model_s']:.1f} s, CasADi "
              f"{t['casadi_s']:.1f} s, post-processing {t['render_s']:.1f} s): "
              + ", ".join(sorted(res.files)), args.quiet)
    print(res.out_dir)
    return 0


def add_generate_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``multiarm generate`` on an argparse subparsers object."""
    from .system import system_presets
    p = subparsers.add_parser(
        "generate", help="emit the model of a system as embeddable C99",
        description="Emit the multi-arm model of SYSTEM as a folder of embeddable C99: "
                    "<prefix>.h (typed API, dimension macros, precision switch), <prefix>.c, "
                    "CMakeLists.txt (static library), manifest.json and README.md. The output "
                    "is deterministic: generating twice gives identical files.",
        epilog="system presets: " + ", ".join(system_presets()) + ". Example: multiarm "
               "generate dual_puma560_rod --precision float -o build/rod_float")
    p.add_argument("system", metavar="SYSTEM",
                   help="a system preset (e.g. dual_puma560_rod) or a system TOML file")
    p.add_argument("-o", "--output", metavar="DIR", default=None,
                   help="output folder (default: generated/<system name>)")
    p.add_argument("--prefix", metavar="NAME", default=None,
                   help="C prefix of every external symbol and file name (default: the system "
                        "name)")
    p.add_argument("--precision", choices=PRECISIONS, default="double",
                   help="default real type of the emitted code (default: double); both remain "
                        "selectable with -D<PREFIX>_SINGLE_PRECISION=0|1")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=_cmd_generate)
    return p


# ---- scaling --------------------------------------------------------------------------------

def scaling(rs=(2, 3, 4, 8, 16), work_dir: str | Path | None = None, cross: bool = True,
            quiet: bool = False, repeat: int = 3) -> list[dict]:
    """Generation time (best of ``repeat``, model build + emission + post-processing, files
    not written) and text size (gcc -O2 x86-64; arm-none-eabi-gcc -Os Cortex-M7 double and
    Cortex-M4F float) of ring systems of r PUMA 560 (``generator.scaling.ring_system``)."""
    import shutil
    import subprocess
    import tempfile
    from .scaling import ring_system
    rows = []
    base = Path(work_dir) if work_dir else Path(tempfile.mkdtemp(prefix="multiarm-scaling-"))
    for r in rs:
        system = ring_system(r)
        out = base / system.name
        runs = [generate_system(system, None, quiet=True).timings for _ in range(repeat)]
        best = min(runs, key=lambda t: t["total_s"])
        res = generate_system(system, out, quiet=True)
        row = {"r": r, "n": system.n, "generate_s": best["total_s"], "model_s": best["model_s"],
               "c_kB": len(res.files[f"{system.name}.c"]) / 1024}
        src = out / f"{system.name}.c"
        obj = out / "x86.o"
        subprocess.run(["gcc", "-std=c99", "-O2", "-c", str(src), "-o", str(obj)], check=True)
        row["text_x86_O2"] = _text_size(["size", str(obj)])
        if cross and shutil.which("arm-none-eabi-gcc"):
            obj = out / "m7.o"
            subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-Os", "-mcpu=cortex-m7",
                            "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb", "-c", str(src),
                            "-o", str(obj)], check=True)
            row["text_m7_Os"] = _text_size(["arm-none-eabi-size", str(obj)])
            obj = out / "m4f.o"
            subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-Os", "-mcpu=cortex-m4",
                            "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb",
                            f"-D{system.name.upper()}_SINGLE_PRECISION=1", "-c", str(src),
                            "-o", str(obj)], check=True)
            row["text_m4f_Os_float"] = _text_size(["arm-none-eabi-size", str(obj)])
        if not quiet:
            print(row, file=sys.stderr, flush=True)
        rows.append(row)
    return rows


def _text_size(cmd: list[str]) -> int:
    import subprocess
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return int(out.strip().split("\n")[-1].split()[0])


def scaling_table(rows: list[dict]) -> str:
    head = ("| r | n | generation (s) | of which model (s) | .c (kB) | text gcc -O2 x86-64 (B) "
            "| text arm -Os M7 double (B) | text arm -Os M4F float (B) |\n"
            "|---|---|---|---|---|---|---|---|")
    lines = [head]
    for w in rows:
        lines.append(f"| {w['r']} | {w['n']} | {w['generate_s']:.2f} | {w['model_s']:.2f} | "
                     f"{w['c_kB']:.0f} | {w['text_x86_O2']} | {w.get('text_m7_Os', '-')} | "
                     f"{w.get('text_m4f_Os_float', '-')} |")
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m generator.codegen")
    sub = parser.add_subparsers(dest="command", required=True)
    add_generate_parser(sub)
    sp = sub.add_parser("scaling", help="generation time and text size against r")
    sp.add_argument("rs", nargs="*", type=int, default=[2, 3, 4, 8, 16])
    sp.set_defaults(func=lambda a: print(scaling_table(scaling(a.rs))) or 0)
    a = parser.parse_args()
    sys.exit(a.func(a))
