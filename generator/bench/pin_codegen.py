"""Pinocchio's own code generation as a contestant of ``multiarm bench`` (issue 15).

The ``pin`` wheel has no ``pinocchio.casadi`` module, so ``benchmarks/pin_codegen.cpp``
instantiates Pinocchio's templates on ``casadi::SX`` in C++ and emits, per arm, the kernel set
``pcg_<name>``: ``_bundle`` (T, J, J̇θ̇, D, E by Pinocchio's two-pass sequence), ``_DE`` (crba +
nonLinearEffects), ``_D`` and ``_E`` (the same as two Functions) and ``_ID`` (rnea), as CasADi C
with CSE, and saves each Function serialised (``Function::save``) for ``composed_step``.

The generator's own per-arm model is emitted as the kernel set ``gen_<name>`` with the same
CasADi options (``emit_kernel_set``), so the two sets differ only in how the expressions were
derived; both are compiled at the bench's flags by ``benchmarks/bench_kernels.c``.

The generator program is compiled once into ``<build>/pin_codegen`` (a few minutes: Pinocchio's
templates on SX) and is cached there; running it takes well under a second per arm.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from ..model.symbolic_arm import SymbolicArm

KERNELS = ("bundle", "DE", "D", "E", "ID")
"""The Functions of a kernel set ``<set>_<kernel>`` (see the module docstring)."""

CODEGEN_OPTIONS = {"with_header": True, "casadi_real": "double", "casadi_int": "int"}
"""CasADi CodeGenerator options of both kernel sets (pin_codegen.cpp sets the same), beside
``prefix`` = ``<set>_cs``."""


def casadi_dir() -> Path | None:
    """The casadi wheel's folder: C++ headers in ``include/casadi``, ``libcasadi.so``."""
    d = Path(ca.__file__).resolve().parent
    if (d / "include" / "casadi" / "casadi.hpp").exists() and (d / "libcasadi.so").exists():
        return d
    return None


def run_generator(binary: Path, model_file: Path, arm: int, name: str, out: Path) -> dict:
    """Run the C++ generator for arm ``arm`` of ``model_file``: ``out/<name>.c``, ``.h`` and
    ``<name>_<kernel>.casadi``, each rewritten only when its content changes (so make keeps
    its objects). Returns the Functions by kernel name."""
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run(
            [str(binary), str(model_file), str(arm), name, tmp], capture_output=True, text=True
        )
        if proc.returncode:
            raise RuntimeError(f"pin_codegen failed: {proc.stderr.strip()}")
        for f in Path(tmp).iterdir():
            _copy_if_changed(f, out / f.name)
    return {k: ca.Function.load(str(out / f"{name}_{k}.casadi")) for k in KERNELS}


def _copy_if_changed(src: Path, dst: Path) -> None:
    if not dst.exists() or dst.read_bytes() != src.read_bytes():
        shutil.copyfile(src, dst)


def inverse_dynamics(arm_model: SymbolicArm) -> tuple[ca.Function, str]:
    """The generator's per-arm inverse dynamics τ(q, q̇, q̈) and how it is formed: the model's
    own Function when it has one (``inverse_dynamics``), otherwise D(q) q̈ + E(q, q̇) from its
    expressions (docs/model.md#arm-dynamics), with CSE."""
    own = getattr(arm_model, "inverse_dynamics", None)
    if isinstance(own, ca.Function):
        return own, f"{own.name()} (the model's inverse dynamics)"
    ex = arm_model.expressions
    qdd = ca.SX.sym("qdd", arm_model.arm.n)
    tau = ca.mtimes(ex["D"], qdd) + ex["E"]
    f = ca.Function(
        "ID",
        [arm_model.q, arm_model.qd, qdd],
        [tau],
        ["q", "qd", "qdd"],
        ["tau"],
        {"cse": True},
    )
    return f, "D q̈ + E (the model has no inverse dynamics of its own)"


def generator_kernels(arm_model: SymbolicArm, name: str) -> dict[str, ca.Function]:
    """The generator's kernel set ``name``: its bundle, D + E, D, E and inverse dynamics."""
    funcs = {
        "bundle": arm_model.bundle,
        "DE": arm_model.dynamics,
        "D": arm_model.mass_matrix,
        "E": arm_model.bias,
        "ID": inverse_dynamics(arm_model)[0],
    }
    return {k: _renamed(f, f"{name}_{k}") for k, f in funcs.items()}


def _renamed(f: ca.Function, name: str) -> ca.Function:
    ins = f.sx_in()
    return ca.Function(name, ins, f.call(ins), f.name_in(), f.name_out(), {"cse": True})


def emit_kernel_set(funcs: dict[str, ca.Function], name: str, out: Path) -> None:
    """CasADi's C of a kernel set as ``out/<name>.c`` and ``.h`` (rewritten only on change),
    with the options of pin_codegen.cpp."""
    cg = ca.CodeGenerator(f"{name}.c", {**CODEGEN_OPTIONS, "prefix": f"{name}_cs"})
    for k in KERNELS:
        cg.add(funcs[k])
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        for f in Path(tmp).iterdir():
            _copy_if_changed(f, out / f.name)
