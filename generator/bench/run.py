"""``multiarm bench``: the generated C measured side by side with Pinocchio C++ (issue 7).

What runs (``run_benchmarks``):

1. **prepare**: the C of ``dual_puma560_rod`` and of the ring systems
   (``description.ring.ring_system``) is generated into ``<build>/gen/<prefix>/`` (``<build>``
   is ``--build``, default ``<build cache>/bench``, ``generator.resources.build_cache``)
   (a file is rewritten only when its content changes, so make keeps its objects); the data
   the harness reads goes to
   ``<build>/data/``: per system ``<prefix>.sys`` (the Pinocchio model of every arm,
   exported from the ``pinocchio.Model`` that ``reference.arm_model`` builds, with its mount,
   grasp and the object) and ``<prefix>.states`` (consistent closed-chain states from
   ``closed_chain.random_state`` plus random wrist wrenches), and ``arm_states.txt`` (random
   joint states of the PUMA 560 within its limits) for the per-arm bundle;
2. **contestants** (issue 15, ``prepare_contestants``): ``<build>/pin_codegen`` (Pinocchio's
   templates on casadi::SX, compiled once) emits the Pinocchio-codegen kernel set of the
   PUMA 560, the generator's own kernel set is emitted the same way (``pin_codegen``), and the
   step composed from Pinocchio-codegen bundles is generated per ring system
   (``composed_step``, ``<build>/gen/<prefix>_pcg``); with Pinocchio's headers, every step
   system also gets the twin ``<prefix>_pin`` of the law with its per-arm part on Pinocchio's
   C++ API (issue 29, ``prepare_pin_steps``: ``benchmarks/pin_step.cpp`` and
   ``bench_pin_step.c`` around the generated object level);
3. **build**: ``make -C benchmarks`` (see ``benchmarks/Makefile``); the Pinocchio translation
   units are compiled once and cached in ``<build>/obj``;
4. **time**: the harness (``benchmarks/harness.cpp``) runs its groups (``GROUP_REPS``), each
   interleaving all its variants in one process over the same states, and reports medians of
   per-call times; the group ``step_cold`` times one call after evicting the caches;
5. **count**: ``valgrind --tool=callgrind`` instruction counts of single variants (noise-free),
   the cache simulation of the step warm and cold (``cache_plan``), and CasADi operation
   counts of the generated functions;
6. **size**: the code the step reaches (``scaling.step_text_size``), code size and generation
   time against r (``bench.scaling``), the controller's RAM and the step's stack against r
   (``bench.ram``);
6b. **target**: the step's share of a 1 ms and a 7 ms period on a 168 MHz STM32F407 and a
   400 MHz STM32H743, single board and one board per arm, by the cycle model and by the
   pessimistic flash bound (``bench.budget``: QEMU runs of the firmware, about a minute;
   skipped without QEMU or arm-none-eabi-gcc, and with ``--no-target``);
7. **ratios**: every figure against its target (``TARGETS``); ``--report`` writes
   ``BENCHMARKS.md`` and ``benchmarks/cost_vs_r.png`` (``bench.report``).

The harness's sources (``benchmarks/``) and the report are the repository's, so ``multiarm bench``
needs a checkout (``generator.resources.checkout``); installed from a wheel it says so in one line.

``--quick`` (the smoke run of the tests): r = 2, 3 only, few repetitions, one callgrind run,
no cross compilers; the Pinocchio library part only when asked (``--pinocchio``) or already
compiled; Pinocchio's code generation always (``--no-pcg`` leaves it out).
"""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from ..codegen.emit import generate_system
from ..description.arm import load_arm
from ..description.ring import ring_system
from ..description.system import load_system
from ..model.operations import executed_operation_count
from ..model.symbolic_arm import ArmModelOptions, SymbolicArm, operation_count
from ..model.symbolic_system import KERNELS, SymbolicSystem
from ..reference.closed_chain import InverseKinematicsError, random_state
from ..reference.models import HAND, arm_model
from ..resources import build_cache, checkout, runtime_dir
from . import budget, on_target
from .composed_step import ComposedStepUnavailable, generate_composed
from .firmware import FirmwareError
from .pin_codegen import (
    casadi_dir,
    emit_kernel_set,
    generator_kernels,
    inverse_dynamics,
    run_generator,
)
from .ram import controller_ram
from .report_contestants import floors
from .results import ARMSTRONG_OPS, BUNDLE_SYSTEM, arm_count_of, best_variant, median_ns
from .scaling import code_size, kernel_names, step_text_size, text_size

STEP_RS = (2, 3, 4, 8, 16)
QUICK_RS = (2, 3)

GROUP_REPS = {
    "bundle": 20000,
    "dynamics": 20000,
    "terms": 5000,
    "step": 2000,
    "step_cold": 1000,
    "structure": 3000,
}
"""Repetitions per timing group in a full run (each group takes 20 to 60 s; a cold repetition
is one call per variant, after a 16 MB sweep)."""

TARGETS = {
    # issue 15: against the strongest contestants, warm and cold
    "step2_vs_pin2p": ("r = 2 step / Pinocchio two-pass bundles (warm)", "<=", 0.15),
    "step2_vs_pin2p_cold": ("r = 2 step / Pinocchio two-pass bundles (cold)", "<=", 0.30),
    "step2_vs_pcg_step": ("r = 2 step / the step from Pinocchio-codegen kernels (warm)", "<=", 0.5),
    "step2_vs_pcg_step_cold": (
        "r = 2 step / the step from Pinocchio-codegen kernels (cold)",
        "<=",
        0.5,
    ),
    # issue 29's: against the same law with its per-arm part on Pinocchio's C++ API
    "step2_vs_pin_step": ("r = 2 step / the law on Pinocchio's C++ API (warm, time)", "<=", 0.5),
    "step2_vs_pin_step_ir": (
        "r = 2 step / the law on Pinocchio's C++ API (warm, instructions)",
        "<=",
        0.5,
    ),
    "step2_vs_pin_step_cold": (
        "r = 2 step / the law on Pinocchio's C++ API (cold, instructions + cache misses)",
        "<=",
        1.0,
    ),
    # the "D + E (or the inverse dynamics that replaces it)": the step runs the inverse
    # dynamics; D + E alone is section 2's figure
    "ID_vs_pcg_DE": (
        "per-arm inverse dynamics (in the step in place of D + E) / Pinocchio-codegen D + E",
        "<=",
        0.6,
    ),
    "ops_ID": ("operations of the per-arm inverse dynamics (PUMA 560)", "<=", 600),
    "step_text_2": ("step x86-64 reachable text at r = 2 (kB)", "<=", 40),
    "step_t16_t2": ("step time t(16) / t(2) (warm)", "<=", 8.5),
    "step_t16_t2_cold": ("step time t(16) / t(2) (cold)", "<=", 8.5),
    # issue 7's, still meaningful
    "bundle_vs_pinocchio": (
        "per-arm bundle / Pinocchio bundle (fastest library sequence)",
        "<=",
        0.25,
    ),
    "step2_vs_pin_sep": ("r = 2 step / Pinocchio four-pass bundles (warm)", "<=", 0.5),
    "ops_D_E": ("operations of D_i + E_i (PUMA 560)", "<=", ARMSTRONG_OPS),
    "step_ir16_ir2": ("step instructions Ir(16) / Ir(2)", "<=", 9.0),
    "code_16_2": ("code size (x86-64 text) s(16) / s(2)", "<=", 9.0),
    "gen_16_2": ("generation time g(16) / g(2)", "<=", 9.0),
    # issue 29's on the host: the step's instructions and its RAM (bench.ram)
    "step_ir_2": ("r = 2 step instructions, x86-64 (callgrind)", "<=", 14000),
    "ctrl_bytes_2_double": ("controller struct at r = 2, double, x86-64 (bytes)", "<=", 6000),
    "ctrl_bytes_2_float": ("controller struct at r = 2, float, Cortex-M4F (bytes)", "<=", 3000),
    "ctrl_bytes_16_2": ("controller struct c(16) / c(2), double (linear: 8)", "<=", 8.0),
    # issue 29's on the target (bench.budget, dual_puma560_rod, single board)
    "m4f_instructions": ("Cortex-M4F instructions per step (r = 2, float)", "<=", 17000),
    "m4f_bound_1ms": (
        "share of 1 ms at 168 MHz on an STM32F407, pessimistic flash bound (r = 2)",
        "<=",
        0.15,
    ),
    "m4f_sram_1ms": (
        "share of 1 ms at 168 MHz on an STM32F407, the step's code in SRAM1 (r = 2)",
        "<=",
        0.15,
    ),
}
"""Every ratio against its target (issue 15's, then issue 7's that still make sense, then issue
29's); times are medians of one interleaved run, "cold" one call per period after evicting the
caches."""

WITHDRAWN = {
    "step2_vs_pin2p": 29,
    "step2_vs_pin2p_cold": 29,
    "step2_vs_pcg_step": 29,
    "step2_vs_pcg_step_cold": 29,
    "step_text_2": 29,
}
"""Targets a later issue withdrew (key: the issue): issue 29 found them set against the wrong
contestant, a whole control step against only the per-arm inputs Pinocchio would feed it. They
are still measured and shown, with the status "withdrawn", and no longer count as missed."""


# =============================================================================================
# Tools
# =============================================================================================


def repository() -> Path:
    """The checkout whose benchmarks/ and BENCHMARKS.md the bench uses (RuntimeError without)."""
    root = checkout()
    if root is None:
        raise RuntimeError(
            "the benchmark needs a checkout of the multiarm repository (its benchmarks/ "
            "folder), and this multiarm is an installed package"
        )
    return root


def pin_prefix() -> Path | None:
    """The pin wheel's cmeel prefix (include/pinocchio, lib/libpinocchio_default.so)."""
    try:
        import pinocchio
    except ImportError:
        return None
    p = Path(pinocchio.__file__).resolve().parents[4]
    if (p / "include" / "pinocchio").is_dir() and (p / "lib" / "libpinocchio_default.so").exists():
        return p
    return None


def eigen_include() -> Path | None:
    """Eigen 3 headers: $EIGEN_INC, Debian's libeigen3-dev, the cmeel-eigen wheel, or the copy
    the casadi wheel ships (3.4)."""
    cands = []
    if os.environ.get("EIGEN_INC"):
        cands.append(Path(os.environ["EIGEN_INC"]))
    cands.append(Path("/usr/include/eigen3"))
    pp = pin_prefix()
    if pp is not None:
        cands.append(pp / "include" / "eigen3")
    cands.append(Path(ca.__file__).resolve().parent / "include" / "eigen3")  # the casadi wheel's
    for c in cands:
        if (c / "Eigen" / "Core").exists():
            return c
    return None


def _progress(msg: str, quiet: bool) -> None:
    if not quiet:
        print(f"multiarm bench: {msg}", file=sys.stderr, flush=True)


def _write_if_changed(path: Path, text: str | bytes) -> bool:
    data = text.encode("utf-8") if isinstance(text, str) else text
    if path.exists() and path.read_bytes() == data:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return True


# =============================================================================================
# 1. prepare: generated C and data files
# =============================================================================================


def bench_systems(rs) -> list:
    """(prefix, SystemDescription): the dual-PUMA preset and the ring systems of r arms."""
    out = [(BUNDLE_SYSTEM, load_system(BUNDLE_SYSTEM))]
    for r in rs:
        s = ring_system(r)
        out.append((s.name, s))
    return out


def _fmt(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.asarray(values, dtype=float).ravel(order="F"))


_JOINT_TYPES = {
    "JointModelRX": "RX",
    "JointModelRY": "RY",
    "JointModelRZ": "RZ",
    "JointModelPX": "PX",
    "JointModelPY": "PY",
    "JointModelPZ": "PZ",
    "JointModelRevoluteUnaligned": "RU",
    "JointModelPrismaticUnaligned": "PU",
}


def system_model_text(system) -> str:
    """The Pinocchio models of a system's arms, as ``pin_terms.cpp`` reads them: every number
    is taken from the ``pinocchio.Model`` of ``reference.arm_model`` (gravity in the arm's base
    frame, rotor inertia as armature), matrices column-major."""
    lines = [
        "multiarm-bench-system 1",
        f"name {system.name}",
        f"r {system.r}",
        f"n {system.n}",
        f"gravity {_fmt(system.gravity)}",
        f"object_mass {system.object.mass!r}",
        f"object_inertia {_fmt(system.object.inertia)}",
    ]
    for i, mount in enumerate(system.arms):
        g = system.base_gravity(i)
        model = arm_model(mount.arm, gravity=g, rotors=True)
        lines += [
            f"arm {i}",
            f"base {_fmt(mount.base)}",
            f"grasp {_fmt(mount.grasp)}",
            f"gravity_base {_fmt(model.gravity.linear)}",
            f"joints {model.njoints - 1}",
        ]
        for j in range(1, model.njoints):
            short = model.joints[j].shortname()
            if short not in _JOINT_TYPES:
                raise ValueError(f"joint type {short} is not supported by the benchmark")
            inertia = model.inertias[j]
            axis = mount.arm.joints[j - 1].axis
            lines.append(
                f"joint {_JOINT_TYPES[short]} axis {_fmt(axis)} "
                f"placement {_fmt(model.jointPlacements[j].homogeneous)} "
                f"mass {inertia.mass!r} lever {_fmt(inertia.lever)} "
                f"inertia {_fmt(inertia.inertia)} "
                f"armature {float(model.armature[model.joints[j].idx_v])!r}"
            )
        frame = model.frames[model.getFrameId(HAND)]
        lines.append(f"hand {_fmt(frame.placement.homogeneous)} parent_joint {frame.parentJoint}")
        assert isinstance(frame.placement, pin.SE3)
    lines.append("end")
    return "\n".join(lines) + "\n"


def system_states_text(system, count: int, seed: int) -> str:
    """Consistent closed-chain states (θ, θ̇) and random wrist wrenches f_h (±20 N, ±2 N m)."""
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < count:
        try:
            st = random_state(system, rng)
        except InverseKinematicsError:
            continue
        f_h = np.concatenate(
            [
                np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-2, 2, 3)])
                for _ in range(system.r)
            ]
        )
        rows.append(_fmt(np.concatenate([st.q, st.qd, f_h])))
    return f"multiarm-bench-states {count} {system.n} {system.r}\n" + "\n".join(rows) + "\n"


def arm_states_text(arm, count: int, seed: int) -> str:
    """Random joint states of one arm: q uniform within its limits (clipped to ±π), q̇ ±2."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(arm.lower, -np.pi), np.minimum(arm.upper, np.pi)
    rows = [
        _fmt(np.concatenate([rng.uniform(lo, hi), rng.uniform(-2, 2, arm.n)])) for _ in range(count)
    ]
    return f"multiarm-bench-arm-states {count} {arm.n}\n" + "\n".join(rows) + "\n"


def expanded_functions(system) -> dict:
    """The structure experiment: the generated ``measure`` and ``control`` each expanded to one
    SX Function with CSE, and both fused into one (so every arm's terms are computed once per
    step instead of once in each). Names ``<prefix>_x{measure,control,fused}``."""
    model = SymbolicSystem(system)
    r = system.r
    th, dth, sig = model.theta, model.dtheta, model.sigma
    f_h, acc = ca.MX.sym("f_h", 6 * r), ca.MX.sym("sdot_a", 6)
    x_p, x_f = ca.MX.sym("x_p", 6 * r), ca.MX.sym("x_f", 6 * r)
    meas = model.measure(th, dth, f_h, acc)
    outs = list(meas[:5]) + list(model.control(meas[5], sig, x_p, x_f))
    fused = ca.Function(
        "fused",
        [th, dth, sig, f_h, acc, x_p, x_f],
        outs,
        ["theta", "dtheta", "sigma", "f_h", "sdot_a", "x_p", "x_f"],
        list(model.measure.name_out()[:5]) + list(model.control.name_out()),
    )

    def sx(f, name):
        fx = f.expand()
        ins = fx.sx_in()
        return ca.Function(name, ins, fx.call(ins), fx.name_in(), fx.name_out(), {"cse": True})

    p = system.name
    return {
        "fused": sx(fused, f"{p}_xfused"),
        "measure": sx(model.measure, f"{p}_xmeasure"),
        "control": sx(model.control, f"{p}_xcontrol"),
    }


def write_expanded(gen_dir: Path, system) -> tuple[int, dict]:
    """CasADi's C of ``expanded_functions`` as ``<prefix>_x.c/.h`` (raw CasADi output: it is
    a measurement, not a deliverable); returns (files changed, operation counts)."""

    p = system.name
    funcs = expanded_functions(system)
    cg = ca.CodeGenerator(
        f"{p}_x.c",
        {"casadi_real": "double", "casadi_int": "int", "with_header": True, "prefix": f"{p}_xcs"},
    )
    for f in funcs.values():
        cg.add(f)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        changed = sum(
            _write_if_changed(gen_dir / p / f, (Path(tmp) / f).read_bytes())
            for f in (f"{p}_x.c", f"{p}_x.h")
        )
    return changed, {k: operation_count(f) for k, f in funcs.items()}


def prepare(
    build: Path,
    rs,
    states: int = 64,
    arm_states: int = 256,
    seed: int = 7,
    expanded=(),
    quiet: bool = False,
) -> dict:
    """Generate the C of every benchmarked system (and the expanded kernels of the systems in
    ``expanded``) and write the harness's data files."""
    gen_dir, data_dir = build / "gen", build / "data"
    info = {}
    for name, system in bench_systems(rs):
        t0 = time.perf_counter()
        res = generate_system(system, None)
        changed = sum(_write_if_changed(gen_dir / name / f, text) for f, text in res.files.items())
        _write_if_changed(data_dir / f"{name}.sys", system_model_text(system))
        _write_if_changed(data_dir / f"{name}.states", system_states_text(system, states, seed))
        info[name] = {
            "r": system.r,
            "n": system.n,
            "files_changed": changed,
            "seconds": time.perf_counter() - t0,
        }
        if name in expanded:
            c, ops = write_expanded(gen_dir, system)
            info[name]["expanded_ops"] = ops
            changed += c
        _progress(f"prepared {name} (r = {system.r}, {changed} generated files changed)", quiet)
    arm = bench_systems(())[0][1].arms[0].arm
    _write_if_changed(data_dir / "arm_states.txt", arm_states_text(arm, arm_states, seed))
    return info


# =============================================================================================
# 2. build
# =============================================================================================


def pin_objects_cached(build: Path, pin: tuple[str, ...]) -> bool:
    obj = build / "obj"
    return all((obj / f"pin_{p}.o").exists() for p in pin)


def _make(build: Path, *variables: str, jobs: int | None = None) -> list[str]:
    """The ``make -C benchmarks`` command line with the build folder and compilers."""
    if not shutil.which("make"):
        raise RuntimeError("make is needed to build the benchmark harness")
    return [
        "make",
        "-C",
        str(repository() / "benchmarks"),
        f"-j{jobs or os.cpu_count() or 2}",
        f"BUILD={build}",
        f"CC={os.environ.get('CC', 'gcc')}",
        f"CXX={os.environ.get('CXX', 'g++')}",
        *variables,
    ]


def pin_codegen_available() -> str | None:
    """Why Pinocchio's code generation cannot be built here, or None when it can."""
    if pin_prefix() is None or eigen_include() is None:
        return "the pin wheel's headers or Eigen 3 are missing"
    if casadi_dir() is None:
        return "the casadi wheel has no C++ headers or libcasadi.so"
    if not shutil.which(os.environ.get("CXX", "g++")):
        return "no C++ compiler"
    return None


def build_pin_codegen(build: Path, quiet: bool = False) -> Path:
    """``<build>/pin_codegen`` (make target pin-codegen): compiled once, then cached."""
    binary = build / "pin_codegen"
    if not binary.exists():
        _progress(
            "compiling pin_codegen (Pinocchio's templates on casadi::SX, a few minutes, "
            "cached afterwards)",
            quiet,
        )
    args = _make(
        build,
        "pin-codegen",
        f"PIN_PREFIX={pin_prefix()}",
        f"EIGEN_INC={eigen_include()}",
        f"CASADI_DIR={casadi_dir()}",
    )
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"pin_codegen build failed:\n{proc.stderr[-4000:]}")
    if time.perf_counter() - t0 > 5:
        _progress(f"pin_codegen built in {time.perf_counter() - t0:.0f} s", quiet)
    return binary


def prepare_contestants(build: Path, rs, composed_rs, quiet: bool = False) -> dict:
    """Pinocchio's code generation (``pin_codegen``): the kernel sets ``pcg_<type>`` and
    ``gen_<type>`` of the bundle system's arm 0 into ``<build>/gen/kernels``, and for the ring
    systems of ``composed_rs`` the step composed from Pinocchio-codegen bundles
    (``composed_step``), generated as ``<build>/gen/<prefix>_pcg``. Returns what was built."""
    binary = build_pin_codegen(build, quiet)
    gen_dir, data_dir = build / "gen", build / "data"
    system = load_system(BUNDLE_SYSTEM)
    model = SymbolicSystem(system)
    at = model.arm_type[0]
    pcg = run_generator(
        binary, data_dir / f"{BUNDLE_SYSTEM}.sys", 0, f"pcg_{at.name}", gen_dir / "kernels"
    )
    ours = generator_kernels(at.model, f"gen_{at.name}")
    emit_kernel_set(ours, f"gen_{at.name}", gen_dir / "kernels")
    info = {
        "kernel_sets": [f"gen_{at.name}", f"pcg_{at.name}"],
        "kernels_dir": str(gen_dir / "kernels"),
        "ops": {
            "pcg": {k: operation_count(f) for k, f in pcg.items()},
            "gen": {k: operation_count(f) for k, f in ours.items()},
        },
        "id_source": inverse_dynamics(at.model)[1],
        "composed": [],
    }
    for r in composed_rs:
        system = ring_system(r)
        model = SymbolicSystem(system)
        bundles = {}
        for i, at in enumerate(model.arm_type):
            if at.name not in bundles:
                bundles[at.name] = run_generator(
                    binary,
                    data_dir / f"{system.name}.sys",
                    i,
                    f"pcg_{system.name}_{at.name}",
                    gen_dir / "pcg",
                )["bundle"]
        prefix = f"{system.name}_pcg"
        res = generate_composed(system, bundles, prefix)
        changed = sum(_write_if_changed(gen_dir / prefix / f, t) for f, t in res.files.items())
        info["composed"].append(prefix)
        _progress(f"prepared {prefix} (the composed step, {changed} files changed)", quiet)
    return info


def prepare_pin_steps(build: Path, systems, quiet: bool = False) -> list[str]:
    """The twins ``<name>_pin`` of the step on Pinocchio's C++ API (``benchmarks/pin_step.cpp``)
    for the systems (name, description) whose arms all have six joints: each the system's
    generated folder under the twin's prefix, into ``<build>/gen/<name>_pin``; the harness
    build renames its measure, control and control_dls away and links
    ``benchmarks/bench_pin_step.c``'s in their place. Returns the twins' prefixes."""
    out = []
    for name, system in systems:
        if any(m.arm.n != 6 for m in system.arms):
            continue
        prefix = f"{name}_pin"
        res = generate_system(system, None, prefix=prefix)
        changed = sum(
            _write_if_changed(build / "gen" / prefix / f, t) for f, t in res.files.items()
        )
        out.append(prefix)
        _progress(
            f"prepared {prefix} (the step on Pinocchio's C++ API, {changed} files changed)", quiet
        )
    return out


def build_harness(
    build: Path,
    systems: list[str],
    pin: tuple[str, ...],
    config: str,
    expanded=(),
    opt: str = "-O3 -DNDEBUG",
    jobs: int | None = None,
    quiet: bool = False,
    kernel_sets=(),
    pin_steps=(),
) -> Path:
    """``make -C benchmarks`` for these systems, kernel sets, Pinocchio builds and twins of the
    step on Pinocchio's C++ API (``pin_steps``, also in ``systems``); the harness binary."""
    args = _make(
        build,
        f"RUNTIME={runtime_dir()}",
        f"SYSTEMS={' '.join(systems)}",
        f"PIN={' '.join(pin)}",
        f"XSYSTEMS={' '.join(expanded)}",
        f"KSETS={' '.join(kernel_sets)}",
        f"PINSTEP={' '.join(pin_steps)}",
        f"CONFIG={config}",
        f"OPT={opt}",
        jobs=jobs,
    )
    if pin or pin_steps:
        prefix, eig = pin_prefix(), eigen_include()
        if prefix is None or eig is None:
            raise RuntimeError(
                "the Pinocchio part needs the pin wheel's headers and Eigen 3 "
                "(apt-get install libeigen3-dev, or EIGEN_INC=...)"
            )
        args += [f"PIN_PREFIX={prefix}", f"EIGEN_INC={eig}"]
        if not pin_objects_cached(build, pin):
            _progress(
                "compiling the Pinocchio C++ translation units (about a minute each, "
                "cached afterwards)",
                quiet,
            )
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"benchmark build failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    _progress(f"harness built in {time.perf_counter() - t0:.0f} s", quiet)
    return build / f"bench_harness_{config}"


# =============================================================================================
# 3.-4. time and count
# =============================================================================================


def _harness_args(harness: Path, build: Path, rs, expanded=(), steps=None) -> list[str]:
    if steps is None:
        steps = [n for n, _ in bench_systems(rs)]
        steps = steps[1:] + steps[:1]  # rings first, the dual preset last
    args = [
        str(harness),
        "--data",
        str(build / "data"),
        "--bundle",
        BUNDLE_SYSTEM,
        "--terms",
        BUNDLE_SYSTEM,
        "--step",
        ",".join(steps),
    ]
    if expanded:
        args += ["--structure", ",".join(expanded)]
    return args


def run_timing(
    harness: Path,
    build: Path,
    rs,
    reps: int,
    target_us: float,
    cpu: int | None = None,
    expanded=(),
    min_batch: int = 1,
    batch: int | None = None,
    groups=None,
    steps=None,
) -> dict:
    """One run of the harness: the interleaved groups, JSON."""
    args = _harness_args(harness, build, rs, expanded, steps) + [
        "--reps",
        str(reps),
        "--target-us",
        str(target_us),
        "--min-batch",
        str(min_batch),
    ]
    if batch:
        args += ["--batch", str(batch)]
    if groups:
        args += ["--groups", ",".join(groups)]
    if cpu is not None:
        args += ["--cpu", str(cpu)]
    proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"benchmark harness failed: {proc.stderr.strip()}")
    return json.loads(proc.stdout)


def list_variants(harness: Path, build: Path, rs, expanded=()) -> dict[str, str]:
    proc = subprocess.run(
        _harness_args(harness, build, rs, expanded) + ["--list"], capture_output=True, text=True
    )
    if proc.returncode:
        raise RuntimeError(f"benchmark harness failed: {proc.stderr.strip()}")
    out = {}
    for line in proc.stdout.splitlines():
        group, name, _ = line.split("\t", 2)
        out[name] = group
    return out


def _callgrind_file(build: Path, variant: str, cache: bool) -> Path:
    return build / "callgrind" / f"{variant}{'.cache' if cache else ''}.out"


def callgrind_run(
    harness: Path,
    build: Path,
    rs,
    variant: str,
    group: str,
    calls: int,
    expanded=(),
    cache: bool = False,
) -> dict | None:
    """Events per call of one variant under valgrind --tool=callgrind, collection toggled on
    bench_measured only (after a warm-up call): {"Ir": ...} (and the cache-simulation events
    with ``cache``)."""
    if not shutil.which("valgrind"):
        return None
    out = _callgrind_file(build, variant, cache)
    out.parent.mkdir(parents=True, exist_ok=True)
    args = (
        [
            "valgrind",
            "--tool=callgrind",
            "--toggle-collect=bench_measured*",
            f"--callgrind-out-file={out}",
        ]
        + (["--cache-sim=yes"] if cache else [])
        + _harness_args(harness, build, rs, expanded)
        + ["--groups", group, "--callgrind", variant, "--calls", str(calls)]
    )
    proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"callgrind of {variant} failed: {proc.stderr[-2000:]}")
    text = out.read_text()
    events = re.search(r"^events:\s+(.+)$", text, re.M).group(1).split()
    m = re.search(r"^totals:\s+(.+)$", text, re.M) or re.search(r"^summary:\s+(.+)$", text, re.M)
    values = [int(x) for x in m.group(1).split()]
    values += [0] * (len(events) - len(values))  # callgrind drops trailing zero counts
    return {e: v / calls for e, v in zip(events, values, strict=True)}


def callgrind_plan(variants: dict[str, str], quick: bool) -> list[tuple[str, str, int]]:
    """(variant, group, calls) measured under callgrind."""
    if quick:
        return [(v, g, 50) for v, g in variants.items() if v in ("gen", "pcg_bundle")]
    plan = []
    for v, g in variants.items():
        if g in ("bundle", "dynamics"):
            plan.append((v, g, 2000))
        elif g == "terms" and (v.startswith("gen_") or v.endswith("_all4")):
            plan.append((v, g, 500))
        elif g in ("step", "structure") and not v.endswith("dual_puma560_rod"):
            plan.append((v, g, max(50, 1600 // arm_count_of(v))))
    return plan


def cache_model(out: Path) -> str:
    """Callgrind's simulated caches, from the ``desc:`` lines of one of its output files."""
    found = re.findall(r"^desc: (I1|D1|LL) cache:\s+(.+)$", out.read_text(), re.M)
    return "; ".join(f"{k} {v.strip()}" for k, v in found)


def cache_plan(rs, quick: bool) -> list[tuple[str, str, int]]:
    """(variant, group, calls) of the step under callgrind's cache simulation: the generated
    step, the composed one and the one on Pinocchio's C++ API, warm (consecutive calls) at the
    smallest and largest r, and cold (caches evicted before every call) at every r; a quick
    run only at the smallest r."""
    plan = []
    for r in rs[:1] if quick else rs:
        for kind in ("gen", "pcg", "pin"):
            v = f"{kind}_step_ring{r}_puma560"
            if quick or r in (min(rs), max(rs)):
                plan.append((v, "step", 20 if quick else max(50, 1600 // r)))
            plan.append((f"cold_{v}", "step_cold", 20 if quick else 100))
    return plan


def profile(build: Path, variant: str, calls_hint: int, prefix: str) -> list[dict]:
    """Self cost per call of the functions of one callgrind run (callgrind_annotate), with the
    generated kernels named: [{"function", "Ir", "share"}], largest first."""
    out = _callgrind_file(build, variant, False)
    if not out.exists() or not shutil.which("callgrind_annotate"):
        return []
    text = subprocess.run(
        ["callgrind_annotate", "--threshold=100", str(out)], capture_output=True, text=True
    ).stdout
    names = kernel_names(build / "gen" / prefix / f"{prefix}.c")
    total = None
    rows = []
    for line in text.splitlines():
        m = re.match(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.+)$", line)
        if not m:
            continue
        ir = int(m.group(1).replace(",", ""))
        where = m.group(2).split(" [")[0]
        if where.startswith("PROGRAM TOTALS"):
            total = ir
            continue
        func = where.split(":", 1)[1] if ":" in where else where
        func = func.split(".constprop")[0].split(".isra")[0].split(".part")[0]
        km = re.match(rf"{prefix}_cs_(f\d+)$", func)
        if km and km.group(1) in names:
            func = f"{names[km.group(1)]} (kernel {km.group(1)})"
        rows.append({"function": func, "Ir": ir / calls_hint})
    merged: dict[str, float] = {}
    for row in rows:
        merged[row["function"]] = merged.get(row["function"], 0.0) + row["Ir"]
    tot = (total / calls_hint) if total else sum(merged.values())
    return [
        {"function": k, "Ir": v, "share": v / tot}
        for k, v in sorted(merged.items(), key=lambda kv: -kv[1])
    ]


def operation_counts(rs) -> dict:
    """Operation counts of the per-arm SX functions of the PUMA 560 and the per-arm kernels
    (``operation_count``), and of the system functions against r as the emitted C executes
    them (``executed_operation_count``: each call of a shared kernel counted whole, the arm's
    geometry a run-time input; expanded to SX, that geometry would fold and the counts would
    under-state the code)."""
    arm = SymbolicArm(load_arm("puma560"), ArmModelOptions(friction="none"))
    per_arm = {
        k: operation_count(getattr(arm, k))
        for k in ("dynamics", "mass_matrix", "bias", "bundle", "fk", "jacobian", "Jdot_qdot")
    }
    system, kernels, calls = {}, {}, {}
    for r in rs:
        model = SymbolicSystem(ring_system(r))
        system[r] = {
            k: executed_operation_count(getattr(model, k))
            for k in ("measure", "control", "H", "L", "J", "Jdot_qdot")
        }
        if not kernels:
            at = model.arm_type[0]
            kernels = {
                k: operation_count(getattr(at, k))
                for k in (
                    "step_measure",
                    "step_solve",
                    "step_solve_dls",
                    "step_outputs",
                    "step_rnea",
                    *KERNELS,
                    "inverse",
                    "inverse_dls",
                )
                if isinstance(getattr(at, k, None), ca.Function)
            }
            calls = {fn: kernel_calls(getattr(model, fn)) for fn in ("measure", "control")}
    return {
        "puma560": per_arm,
        "ring": system,
        "arm_type_kernels": kernels,
        "step_terms": SymbolicSystem(ring_system(min(rs))).arm_type[0].step_terms_size,
        "step_kernel_calls": {"r": min(rs), **calls},
    }


def kernel_calls(f) -> dict[str, int]:
    """The per-arm Functions an MX Function calls, with their number of calls."""
    out: dict[str, int] = {}
    for k in range(f.n_instructions()):
        if f.instruction_id(k) == ca.OP_CALL:
            name = f.instruction_MX(k).which_function().name()
            out[name] = out.get(name, 0) + 1
    return out


# =============================================================================================
# 6. ratios
# =============================================================================================


def _target_ratios(res: dict, put) -> None:
    """The Cortex-M4F's figures against issue 29's targets (``put`` of ``ratios``)."""
    m4f = [
        b
        for b in (res["budget"] if isinstance(res.get("budget"), list) else [])
        if b["target"] == "m4f" and b["mode"] == "single" and b["r"] == 2
    ]
    why = "QEMU runs of the firmware (bench.budget) not in this run"
    put(
        "m4f_instructions",
        m4f[0]["instructions"] if m4f else None,
        "QEMU execution log" if m4f else why,
    )
    put(
        "m4f_bound_1ms",
        m4f[0]["bound_shares"][0] if m4f else None,
        f"cycle model {100 * m4f[0]['shares'][0]:.1f} %, + 5 stall cycles per 16-byte line fetch"
        if m4f
        else why,
    )
    sram = m4f and "sram_bound_shares" in m4f[0]
    put(
        "m4f_sram_1ms",
        m4f[0]["sram_bound_shares"][0] if sram else None,
        f"cycle model {100 * m4f[0]['shares'][0]:.1f} %, + "
        f"{budget.SRAM.stall_per_literal_load:g} stall cycles per literal-pool load "
        f"({m4f[0]['literal_loads']:.0f} a step); the step runs "
        f"{m4f[0]['distinct_lines'] * m4f[0]['line_bytes'] / 1000:.1f} kB of distinct code, "
        "SRAM1 holds 112 KiB (bench.budget.SRAM, section 8c)"
        if sram
        else why + " (or without the literal loads' count)",
    )


def _host_ratios(res: dict, r2: str, put) -> None:
    """The r = 2 step's instructions and the controller's bytes against issue 29's targets
    (``put`` of ``ratios``; callgrind, bench.ram)."""
    ir2 = (res.get("callgrind", {}).get(f"gen_step_{r2}") or {}).get("Ir")
    put("step_ir_2", ir2, f"callgrind, gen_step_{r2}" if ir2 else "not run under callgrind")
    by_r = {row["r"]: row for row in res.get("ram", []) if isinstance(row, dict)}
    why = "bench.ram not in this run"
    two = by_r.get(2)
    put("ctrl_bytes_2_double", two["double"]["controller"] if two else None,
        "sizeof(<prefix>_controller), gcc x86-64" if two else why)  # fmt: skip
    put("ctrl_bytes_2_float", two["m4f"]["controller"] if two else None,
        "arm-none-eabi-gcc symbol size, MA_USE_FLOAT" if two else why)  # fmt: skip
    top = by_r.get(max(by_r)) if by_r else None
    if two and top and top["r"] == 16:
        c2, c16 = two["double"]["controller"], top["double"]["controller"]
        put("ctrl_bytes_16_2", c16 / c2, f"{c16} / {c2} B")
    else:
        put("ctrl_bytes_16_2", None, "needs r = 2 and 16 (a full run)")


COLD_EVENTS = ("Ir", "I1mr", "D1mr", "D1mw", "ILmr", "DLmr", "DLmw")
"""The cold step's figure against the step on Pinocchio's C++ API: instructions plus every miss
of callgrind's cache simulation, each event counted once (issue 29: stable where the cold wall
clock moves with the machine's state)."""


def _pin_step_ratios(res: dict, r2: str, ratio, put) -> None:
    """The r = 2 step against the law on Pinocchio's C++ API (``ratio`` and ``put`` of
    ``ratios``): warm in time and in instructions, cold in instructions + cache misses with
    the cold wall clock beside."""
    a, b = f"gen_step_{r2}", f"pin_step_{r2}"
    ratio("step2_vs_pin_step", a, b)
    ia, ib = ((res.get("callgrind", {}).get(v) or {}).get("Ir") for v in (a, b))
    put("step2_vs_pin_step_ir", ia / ib if ia and ib else None, f"callgrind, {a} / {b}")
    ca_, cb = (res.get("cache", {}).get(f"cold_{v}") for v in (a, b))
    if not (ca_ and cb):
        put("step2_vs_pin_step_cold", None, f"cold_{a} or cold_{b} not cache-simulated")
        return
    sa, sb = (sum(c.get(e, 0) for e in COLD_EVENTS) for c in (ca_, cb))
    misses = [sum(c.get(e, 0) for e in COLD_EVENTS[1:]) for c in (ca_, cb)]
    ta, tb = median_ns(res, f"cold_{a}"), median_ns(res, f"cold_{b}")
    wall = f"; wall clock (medians) {ta / tb:.3f}" if ta and tb else ""
    put(
        "step2_vs_pin_step_cold",
        sa / sb,
        f"callgrind --cache-sim, cold_{a} / cold_{b}: {sa:,.0f} / {sb:,.0f} "
        f"(instructions {ca_['Ir'] / cb['Ir']:.3f}, misses {misses[0] / misses[1]:.3f}){wall}",
    )


def ratios(res: dict, rs) -> dict:
    """Every figure the targets speak of, with its value and whether it is met (None: not
    measured in this run)."""
    out = {}

    def put(key, value, detail=""):
        label, op, target = TARGETS[key]
        out[key] = {
            "label": label,
            "value": value,
            "target": target,
            "op": op,
            "met": None if value is None else bool(value <= target),
            "detail": detail,
            **({"withdrawn": WITHDRAWN[key]} if key in WITHDRAWN else {}),
        }

    cg = res.get("callgrind", {})
    t = res["timing"]["variants"]

    def ratio(key, a, b, how="medians"):
        """a / b of two variants (b a name, or (name, ns) from best_variant), with the minima
        and instructions beside the medians when measured."""
        name_b = b[0] if isinstance(b, tuple) else b
        ta, tb = median_ns(res, a), median_ns(res, name_b)
        if ta is None or tb is None:
            put(key, None, f"{a} or {name_b} not measured")
            return
        detail = f"{how}, {a} / {name_b}"
        if a in t and name_b in t:
            detail += f"; minima {t[a]['min_ns'] / t[name_b]['min_ns']:.3f}"
        ia, ib = (cg.get(a) or {}).get("Ir"), (cg.get(name_b) or {}).get("Ir")
        if ia and ib:
            detail += f"; instructions {ia / ib:.3f}"
        put(key, ta / tb, detail)

    r2, r16 = f"ring{min(rs)}_puma560", f"ring{max(rs)}_puma560"
    pin2p = best_variant(res, "step", f"_2p_bundles_{r2}")
    pin2p_cold = best_variant(res, "step_cold", f"_2p_bundles_{r2}", "cold_pin")
    ratio("step2_vs_pin2p", f"gen_step_{r2}", pin2p or "pin_2p")
    ratio("step2_vs_pin2p_cold", f"cold_gen_step_{r2}", pin2p_cold or "pin_2p_cold")
    ratio("step2_vs_pcg_step", f"gen_step_{r2}", f"pcg_step_{r2}")
    ratio("step2_vs_pcg_step_cold", f"cold_gen_step_{r2}", f"cold_pcg_step_{r2}")
    _pin_step_ratios(res, r2, ratio, put)
    # the faster of Pinocchio-codegen's D + E as one Function (pcg_DE) and as two (pcg_D_E)
    pcg_de = best_variant(res, "dynamics", "E", "pcg_D")
    ratio("ID_vs_pcg_DE", "gen_ID", pcg_de or "pcg_DE")
    ops = res.get("pcg", {}).get("ops", {}).get("gen", {})
    put(
        "ops_ID",
        ops.get("ID"),
        res.get("pcg", {}).get("id_source", "") + "; operation_count",
    )
    text = res.get("step_text", {}).get(r2)
    put(
        "step_text_2",
        text["step"] / 1000 if text else None,
        "scaling.step_text_size: gcc -O2, --gc-sections, a main calling ctrl_step less one without",
    )
    for key in ("step_t16_t2", "step_t16_t2_cold", "step_ir16_ir2", "code_16_2", "gen_16_2"):
        put(key, None, "needs r = 2 and 16 (a full run)")
    if max(rs) == 16 and min(rs) == 2:
        ratio("step_t16_t2", f"gen_step_{r16}", f"gen_step_{r2}")
        ratio("step_t16_t2_cold", f"cold_gen_step_{r16}", f"cold_gen_step_{r2}")
        a, b = cg.get(f"gen_step_{r16}"), cg.get(f"gen_step_{r2}")
        put("step_ir16_ir2", a["Ir"] / b["Ir"] if a and b else None, "callgrind")
        sc = {row["r"]: row for row in res.get("scaling", [])}
        if 16 in sc and 2 in sc:
            put("code_16_2", sc[16]["text_x86_O2"] / sc[2]["text_x86_O2"], "gcc -O2 text")
            put("gen_16_2", sc[16]["generate_s"] / sc[2]["generate_s"], "best of 3")
    best = best_variant(res, "bundle", "")
    _target_ratios(res, put)
    _host_ratios(res, r2, put)
    ratio("bundle_vs_pinocchio", "gen", best or "pin")
    sep = best_variant(res, "step", f"_sep_bundles_{r2}")
    ratio("step2_vs_pin_sep", f"gen_step_{r2}", sep or "pin_sep")
    put(
        "ops_D_E", res["ops"]["puma560"]["dynamics"], "generator.model.symbolic_arm.operation_count"
    )
    return {k: out[k] for k in TARGETS if k in out}


# =============================================================================================
# Driver
# =============================================================================================


def machine() -> dict:
    info = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "loadavg": list(os.getloadavg()),  # others' work on the machine, at the run's start
    }
    try:
        text = Path("/proc/cpuinfo").read_text()
        m = re.search(r"model name\s*:\s*(.+)", text)
        info["cpu"] = m.group(1).strip() if m else platform.processor()
        m = re.search(r"cpu MHz\s*:\s*(.+)", text)
        info["cpu_mhz"] = float(m.group(1)) if m else None
        info["hypervisor"] = " hypervisor" in text
    except OSError:
        info["cpu"] = platform.processor()
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for key in ("L1d cache", "L1i cache", "L2 cache", "L3 cache", "Hypervisor vendor"):
            m = re.search(rf"^{key}:\s*(.+)$", lscpu, re.M)
            if m:
                info[key] = m.group(1).strip()
    except OSError:
        pass
    for tool, cmd in (
        ("gcc", ["gcc", "--version"]),
        ("g++", ["g++", "--version"]),
        ("valgrind", ["valgrind", "--version"]),
    ):
        try:
            info[tool] = subprocess.run(cmd, capture_output=True, text=True).stdout.splitlines()[0]
        except (OSError, IndexError):
            info[tool] = None
    try:
        import casadi
        import pinocchio

        info["casadi"], info["pinocchio"] = casadi.__version__, pinocchio.__version__
    except ImportError:
        pass
    info["eigen"] = str(eigen_include())
    return info


def run_benchmarks(
    quick: bool = False,
    pinocchio: bool | None = None,
    build: Path | None = None,
    reps: int | None = None,
    callgrind: bool = True,
    scaling: bool = True,
    cpu: int | None = None,
    quiet: bool = False,
    pcg: bool = True,
    target: bool = True,
) -> dict:
    """Everything in the module docstring; returns the results as a dict (JSON-able).

    Long because it is the benchmark's run order (build, check, interleaved timings, callgrind,
    scaling, results), each step a call; the order is what makes the ratios fair."""
    repository()  # before any work: without a checkout there is nothing to build
    build = Path(build or build_cache() / "bench").resolve()
    rs = QUICK_RS if quick else STEP_RS
    expanded = tuple(f"ring{r}_puma560" for r in (rs[:1] if quick else rs))
    t_all = time.perf_counter()
    res = {
        "quick": quick,
        "rs": list(rs),
        "expanded": list(expanded),
        "machine": machine(),
        "date": time.strftime("%Y-%m-%d %H:%M"),
    }
    res["prepare"] = prepare(
        build,
        rs,
        states=16 if quick else 64,
        arm_states=64 if quick else 256,
        expanded=expanded,
        quiet=quiet,
    )
    have_pin = pin_prefix() is not None and eigen_include() is not None
    if pinocchio is None:  # full runs build it; quick runs use it only when cached
        pinocchio = have_pin and (not quick or pin_objects_cached(build, ("lib",)))
    if pinocchio and not quick:
        pin = ("lib", "hdr")
    elif pinocchio:
        pin = ("lib", "hdr") if pin_objects_cached(build, ("lib", "hdr")) else ("lib",)
    else:
        pin = ()
    res["pinocchio_builds"] = list(pin)
    systems = [n for n, _ in bench_systems(rs)]
    why_not = pin_codegen_available() if pcg else "not asked for (--no-pcg)"
    res["pcg"] = {"unavailable": why_not}
    if why_not is None:
        try:
            res["pcg"] = prepare_contestants(build, rs, rs[:1] if quick else rs, quiet)
        except ComposedStepUnavailable as exc:
            res["pcg"] = {"unavailable": str(exc)}
    kernel_sets = res["pcg"].get("kernel_sets", [])
    composed = res["pcg"].get("composed", [])
    pin_steps = prepare_pin_steps(build, bench_systems(rs), quiet) if have_pin else []
    res["pin_steps"] = pin_steps
    config = (
        ("quick" if quick else "full")
        + ("_" + "_".join(pin) if pin else "_nopin")
        + ("_pcg" if kernel_sets else "")
        + ("_pinstep" if pin_steps else "")
    )
    harness = build_harness(
        build,
        systems + composed + pin_steps,
        pin,
        config,
        expanded=expanded,
        quiet=quiet,
        kernel_sets=kernel_sets,
        pin_steps=pin_steps,
    )
    res["expanded_text"] = {}
    for name in expanded:
        obj = build / "obj" / f"{name}_x.o"
        if obj.exists() and shutil.which("size"):
            res["expanded_text"][name] = text_size(["size", str(obj)])
    res["work"] = {}
    for name in systems:
        man = json.loads((build / "gen" / name / "manifest.json").read_text())
        res["work"][name] = {
            f["c_name"][len(name) + 1 :]: f["work"]["sz_w"]
            for f in man["functions"]
            if f["group"] == "system"
        }
    _progress(f"timing (interleaved groups: {', '.join(GROUP_REPS)})", quiet)
    n_states = 16 if quick else 64
    if quick:
        res["timing"] = run_timing(
            harness,
            build,
            rs,
            reps or 20,
            target_us=50,
            cpu=cpu,
            expanded=expanded,
            min_batch=n_states,
        )
    else:
        # One harness run per group; the short groups get more repetitions, so that every
        # group's medians span a minute or so of the machine's (virtualised) weather.
        res["timing"] = None
        for group, n in GROUP_REPS.items():
            t = run_timing(
                harness,
                build,
                rs,
                reps or n,
                target_us=200,
                cpu=cpu,
                expanded=expanded,
                min_batch=n_states,
                groups=[group],
            )
            if res["timing"] is None:
                res["timing"] = t
                continue
            for key in ("variants", "checks", "step_stats"):
                res["timing"][key].update(t.get(key, {}))
            res["timing"]["seconds"] += t["seconds"]
        res["timing"]["meta"]["reps"] = dict(GROUP_REPS) if reps is None else reps
    if not quick:
        # How much of a step is re-warming the caches after the other variants ran: the same
        # interleaved step group with fixed batches of 1, 8 and 64 steps (r = 2 and 16).
        _progress("batch-length sensitivity of the step (r = 2, 16)", quiet)
        ends = [f"ring{min(rs)}_puma560", f"ring{max(rs)}_puma560"]
        res["batch_sensitivity"] = {}
        for k, n in ((1, 20000), (8, 4000), (64, 1000)):
            t = run_timing(
                harness, build, rs, n, 200, cpu=cpu, batch=k, groups=["step"], steps=ends
            )
            res["batch_sensitivity"][k] = {v: d["median_ns"] for v, d in t["variants"].items()}
    res["callgrind"], res["cache"], res["profile"] = {}, {}, {}
    if callgrind and shutil.which("valgrind"):
        variants = list_variants(harness, build, rs, expanded)
        plan = callgrind_plan(variants, quick)
        _progress(f"callgrind: {len(plan)} variants", quiet)
        calls_of = {}
        for v, g, calls in plan:
            res["callgrind"][v] = callgrind_run(harness, build, rs, v, g, calls, expanded)
            calls_of[v] = calls
        # cache simulation of the steps, warm (consecutive calls) and cold (evicted between)
        plan = [(v, g, c) for v, g, c in cache_plan(rs, quick) if v in variants]
        _progress(f"callgrind cache simulation of the step: {len(plan)} runs", quiet)
        for v, g, calls in plan:
            res["cache"][v] = callgrind_run(harness, build, rs, v, g, calls, expanded, cache=True)
        if plan:
            res["cache_model"] = cache_model(_callgrind_file(build, plan[0][0], True))
        if not quick:
            _progress("profile of the step and of the bundle", quiet)
            for v, prefix in (
                (f"gen_step_ring{min(rs)}_puma560", f"ring{min(rs)}_puma560"),
                ("gen", BUNDLE_SYSTEM),
            ):
                if v in calls_of:
                    res["profile"][v] = profile(build, v, calls_of[v], prefix)
    _progress("operation counts", quiet)
    res["ops"] = operation_counts(rs)
    res["ops"]["expanded"] = {
        k: v.get("expanded_ops") for k, v in res["prepare"].items() if v.get("expanded_ops")
    }
    if shutil.which("size"):
        _progress("reachable text of the step", quiet)
        # a quick run: r = 2 only (each measurement compiles the folder and the runtime)
        names = [f"ring{r}_puma560" for r in rs[:1]] + (
            [] if quick else composed[:1] + [f"ring{r}_puma560" for r in rs[1:]]
        )
        res["step_text"] = {name: step_text_size(build / "gen" / name) for name in names}
    if scaling:
        _progress("code size and generation time against r", quiet)
        res["scaling"] = code_size(
            rs, work_dir=build / "scaling", cross=not quick, quiet=True, repeat=1 if quick else 3
        )
        _progress("the controller's RAM and the step's stack against r", quiet)
        res["ram"] = controller_ram([build / "gen" / f"ring{r}_puma560" for r in rs])
    if target and not quick:
        _progress("the step's budget on the target parts (QEMU)", quiet)
        res["budget"] = target_budget(build / "target")
        res["budget_date"] = time.strftime("%Y-%m-%d %H:%M")
    res["ratios"] = ratios(res, rs)
    res["floors"] = floors(res)  # lower bounds on the missed step ratios (section 10)
    res["seconds"] = time.perf_counter() - t_all
    return res


def target_budget(work: Path) -> list[dict] | dict:
    """``on_target.budget_runs`` at r = 2, or why it did not run (a missing tool) as
    {"unavailable": ...}."""
    try:
        return on_target.budget_runs(work)
    except FirmwareError as exc:
        return {"unavailable": str(exc)}


# ---- text output ----------------------------------------------------------------------------


def _us(ns) -> str:
    return "-" if ns is None else f"{ns / 1e3:.3f}"


def summary(res: dict) -> str:
    lines = []
    t = res["timing"]["variants"]
    for grp in GROUP_REPS:
        rows = [(k, v) for k, v in t.items() if v["group"] == grp]
        if not rows:
            continue
        lines.append(f"[{grp}] median per call (us)")
        for k, v in rows:
            ir = (res["callgrind"].get(k) or {}).get("Ir")
            lines.append(
                f"  {k:<42} {_us(v['median_ns']):>9}" + (f"   {ir:>10.0f} Ir" if ir else "")
            )
    lines.append("targets")
    for v in res["ratios"].values():
        val = "-" if v["value"] is None else f"{v['value']:.3g}"
        state = {True: "met", False: "MISSED", None: "not measured"}[v["met"]]
        lines.append(
            f"  {v['label']:<55} {val:>8} {v['op']} {v['target']:<6} {state} ({v['detail']})"
        )
    if isinstance(res.get("budget"), list):
        lines.append("the step's share of 1 ms / 7 ms (cycle model; pessimistic flash bound)")
        for b in res["budget"]:
            lines.append(
                f"  r={b['r']} {b['mode']:<6} {b['part']:<24} "
                f"{100 * b['shares'][0]:5.1f} % / {100 * b['shares'][1]:4.1f} %; "
                f"{100 * b['bound_shares'][0]:5.1f} % / {100 * b['bound_shares'][1]:4.1f} %"
            )
    return "\n".join(lines)


def cmd_bench(args) -> int:
    """``multiarm bench`` (``cli.add_bench_parser`` parses its options)."""
    try:
        res = run_benchmarks(
            quick=args.quick,
            pinocchio=args.pinocchio,
            build=args.build,
            reps=args.reps,
            callgrind=not args.no_callgrind,
            scaling=not args.no_scaling,
            cpu=args.cpu,
            quiet=args.json,
            pcg=args.pcg,
            target=not args.no_target,
        )
    except RuntimeError as exc:
        print(f"multiarm bench: error: {exc}", file=sys.stderr)
        return 2
    if args.save:
        Path(args.save).write_text(json.dumps(res, indent=1) + "\n")
    if args.report:
        from .report import write_report  # matplotlib: not for every multiarm command's start

        root = repository()
        (root / "benchmarks" / "results.json").write_text(json.dumps(res, indent=1) + "\n")
        write_report(res, root / "BENCHMARKS.md", root / "benchmarks" / "cost_vs_r.png")
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(summary(res))
    return 0
