"""``multiarm generate``: the multi-arm model emitted as embeddable C99 (issue 4).

What is emitted for a system with prefix ``p`` (``P`` = upper case):

* ``p.h``: dimension macros (``P_R``, ``P_N``, ``P_N_ARM<i>``, ``P_NPAYLOAD``, the work sizes
  ``P_SZ_*``), the joint position, torque and speed limits of the descriptions as initialisers
  (``P_JOINT_LOWER``, ``P_JOINT_UPPER``, ``P_TAU_MAX``, ``P_QD_MAX``; 1e9 standing for none),
  the description's object as the default run-time payload (``P_PAYLOAD_DEFAULT``), gravity
  (``P_GRAVITY``), the home configuration (``P_HOME``) and the base poses (``P_BASE_POSES``),
  the package and API versions and the description's digest (``P_GENERATOR_VERSION``,
  ``P_API_VERSION``, ``P_DESCRIPTION_SHA256``), the
  precision switch (``P_SINGLE_PRECISION`` selects ``typedef float/double p_real``, the suffix
  of numeric literals ``P_C(x)`` and the libm function family ``P_MATH(sin)`` = sin or sinf),
  the caller-owned work struct ``p_work`` and one documented typed function per quantity;
* ``p.c``: CasADi's code (its calling convention arg/res/iw/w underneath, every CasADi function
  ``static``), post-processed so that it is clean at ``-std=c99 -Wall -Wextra -Wpedantic
  -Werror -Wdouble-promotion -Wconversion -Wshadow -Wcast-qual -Wstrict-prototypes
  -Wmissing-prototypes`` (gcc and clang), followed by the typed wrappers;
* ``CMakeLists.txt`` (static library target ``p_model``, alias ``p::model``), ``manifest.json``,
  ``README.md``; with ``--runtime`` also the control runtime's sources (``runtime/``),
  ``example/main.c`` and their targets ``p::runtime``, ``p_example`` (``embed``).

Code sharing: the per-arm Functions (the system Functions' kernels of
``symbolic_system.KERNELS``, ``ArmType.inverse``, ``.inverse_dls``, the control step's
``.step_measure``, ``.step_torque``, ``.step_torque_dls`` and the base-frame ``SymbolicArm``
Functions) are SX Functions built once per arm *type*; every MX
system Function calls them, and CasADi's code generator emits each called
Function once. The per-arm typed wrappers of arms of one type call the same kernel. So adding
an arm of an existing type adds only the O(r) glue of the MX graphs and wrappers.

The post-processing of CasADi's C is in ``c_cleanup``, the C API (one spec per typed
function) in ``c_api`` and the rendering of the files in ``c_render``.

Determinism: nothing time- or path-dependent is written; CasADi's output is a function of the
expression graphs, which are built in a fixed order.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import re
import sys
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from ..description.chain import links_massless
from ..description.fields import DescriptionError, excerpt
from ..description.kinematics import jacobian_gram_bound
from ..description.names import prefix_problem, reserved_clash
from ..description.system import load_system, system_presets
from ..interrupts import raise_if_interrupted
from ..model.symbolic_arm import FRICTION_MODES
from ..model.symbolic_system import SymbolicSystem, SystemModelOptions
from ..resources import runtime_dir
from ..resources import runtime_files as runtime_paths
from .api import ARM_KERNELS, SYSTEM_DOCS, build_specs
from .cleanup import clean_casadi_source
from .embed import render_example, runtime_files
from .output import prepare_output, sha256_text, write_output
from .render import render_cmake, render_header, render_manifest, render_readme, render_source

PRECISIONS = ("double", "float")

# libm functions CasADi can emit; each has a float sibling named with an "f" suffix (C99 7.12).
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
            out.append(
                (f"{at.name}_{k}", _renamed(getattr(at.model, k), f"{prefix}_{at.name}_{k}_casadi"))
            )
    for i, split in enumerate(model.arm_split):
        for k, f in split.items():
            out.append((f"arm{i}_{k}", _renamed(f, f"{prefix}_arm{i}_{k}_casadi")))
    return out


def emit_casadi(funcs: list[tuple[str, ca.Function]], prefix: str) -> str:
    """CasADi's C for ``funcs`` in one translation unit (not yet cleaned)."""
    cg = ca.CodeGenerator(
        f"{prefix}_raw.c",
        {
            "casadi_real": f"{prefix}_real",
            "casadi_int": "int",
            "prefix": f"{prefix}_cs",
            "with_header": False,
            "with_export": False,
            "verbose": False,
            "include_math": False,
            "with_mem": False,
        },
    )
    for _, f in funcs:
        cg.add(f)
    return cg.dump()


# =============================================================================================
# Driver
# =============================================================================================


PRESET = "preset:"
"""How the manifest names a packaged file: ``preset:<system or arm name>``."""


def _digest(data: bytes) -> str:
    """sha256 of a text file's bytes with CRLF line ends read as LF (a checkout with
    autocrlf hashes as the same file)."""
    return hashlib.sha256(data.replace(b"\r\n", b"\n")).hexdigest()


def _preset_name(path: str) -> str | None:
    """``name`` of a description path written ``<preset name>`` (``Reader.file`` of a preset)."""
    return (
        path[len("<preset ") : -1] if path.startswith("<preset ") and path.endswith(">") else None
    )


def _relative(path: str | Path, base: Path | None) -> str:
    """``path`` relative to ``base`` in POSIX form (``..`` allowed); its bare name when it has
    none (another drive, or no base)."""
    p = Path(path).resolve()
    if base is not None:
        try:
            return Path(os.path.relpath(p, base.resolve())).as_posix()
        except ValueError:
            pass
    return p.name


def description_inputs(system) -> list[dict]:
    """Every file the model of ``system`` (a SystemDescription) is built from, each once, in
    order: the system file, then per arm its arm file and, for a URDF arm, its URDF. Each is
    ``{"kind": "system" | "arm" | "urdf", "path": ..., "sha256": ...}`` with a path that does not
    depend on the machine: ``preset:<name>`` for a packaged system or arm, the ``urdf`` key as
    written for an ``example-robot-data:`` URDF, otherwise relative to the system file's folder.
    A system built in memory (no file) has ``path`` "<memory>" and ``sha256`` None."""
    out: list[dict] = []
    seen: set[str] = set()

    def add(kind: str, path: str, digest: str | None) -> None:
        if path not in seen:
            seen.add(path)
            out.append({"kind": kind, "path": path, "sha256": digest})

    name = _preset_name(system.path)
    base = None
    if name is not None:
        data = (resources.files("generator.presets.systems") / f"{name}.toml").read_bytes()
        add("system", PRESET + name, _digest(data))
    elif Path(system.path).is_file():
        base = Path(system.path).parent
        add("system", Path(system.path).name, _digest(Path(system.path).read_bytes()))
    else:
        add("system", system.path, None)
    for mount in system.arms:
        arm = mount.arm
        arm_name = _preset_name(arm.path)
        if arm_name is not None:
            data = (resources.files("generator.presets.arms") / f"{arm_name}.toml").read_bytes()
            add("arm", PRESET + arm_name, _digest(data))
        elif Path(arm.path).is_file():
            add("arm", _relative(arm.path, base), _digest(Path(arm.path).read_bytes()))
        else:
            add("arm", arm.path, None)
        if arm.urdf_path:
            if arm.urdf.startswith("example-robot-data:"):
                label = arm.urdf
            elif arm_name is not None:
                label = f"{PRESET}{arm_name}/{arm.urdf}"
            else:
                label = _relative(arm.urdf_path, base)
            add("urdf", label, _digest(Path(arm.urdf_path).read_bytes()))
    return out


def description_digest(inputs: list[dict], model_options: dict) -> str | None:
    """The manifest's ``description_sha256``: sha256 of the canonical JSON of the inputs' kinds
    and content hashes, in order, and the model options (file names do not enter: a renamed or
    moved copy of the same files gives the same digest). None when an input has no file."""
    if any(i["sha256"] is None for i in inputs):
        return None
    blob = json.dumps(
        {
            "inputs": [[i["kind"], i["sha256"]] for i in inputs],
            "model_options": model_options,
        },
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def model_options_record(options: SystemModelOptions) -> dict:
    """Every field of ``options`` (manifest ``model_options``; ``SystemModelOptions(**it)``
    rebuilds them)."""
    return dataclasses.asdict(options)


def _progress(msg: str, quiet: bool) -> None:
    raise_if_interrupted()  # a Ctrl-C CasADi swallowed stops the run at the next stage
    if not quiet:
        print(f"multiarm generate: {msg}", file=sys.stderr, flush=True)


def _check_inertia(system, options: SystemModelOptions) -> None:
    """Refuse an arm whose links are all massless when the model leaves out the rotors: its
    joints then carry no inertia at all and D is singular (the description loads because its
    armatures make D regular)."""
    if options.rotors:
        return
    for mount in system.arms:
        if links_massless(mount.arm.joints):
            raise DescriptionError(
                mount.arm.path,
                "",
                f"every link of arm {mount.arm.name!r} is massless and inertia-free, so without "
                "rotors (--no-rotors) its joint-space inertia D is zero; keep --rotors or give "
                "the links their masses",
            )


def _check_prefix(prefix: str) -> None:
    problem = prefix_problem(prefix)
    if problem:
        raise ValueError(f"prefix {excerpt(prefix)} {problem}")


_DEFINE = re.compile(r"^\s*#\s*define\s+([A-Za-z_][A-Za-z0-9_]*)", re.MULTILINE)


def _runtime_macros() -> set[str]:
    """Every macro the runtime's sources define (its private ones share a translation unit
    with the generated header)."""
    root = runtime_dir()
    return {
        m for rel in runtime_paths(root) for m in _DEFINE.findall((root / rel).read_text("utf-8"))
    }


def _check_names(files: dict, prefix: str) -> None:
    """Refuse C whose macros or identifiers redefine the C library's or the runtime's
    (``description.names.reserved_clash``): the generated header shares translation units
    with both. Raises ValueError naming the clash, before anything is written."""
    ours = re.compile(rf"\b(?:{prefix}|{prefix.upper()})_[A-Za-z0-9_]+\b")
    runtime = _runtime_macros()
    for name, text in files.items():
        if not name.endswith((".h", ".c")) or name.startswith("runtime/"):
            continue
        for ident in sorted(set(ours.findall(text)) | set(_DEFINE.findall(text))):
            where = reserved_clash(ident) or ("the runtime" if ident in runtime else None)
            if where:
                raise ValueError(
                    f"prefix {excerpt(prefix)}: the generated {name} would define {ident}, "
                    f"which {where} defines too; choose another prefix (--prefix)"
                )


@dataclass
class GenerationResult:
    out_dir: Path
    files: dict  # file name -> text
    timings: dict  # stage -> seconds


def generate_system(
    system,
    out_dir: str | Path | None,
    prefix: str | None = None,
    precision: str = "double",
    options: SystemModelOptions | None = None,
    quiet: bool = True,
    force: bool = False,
    runtime: bool = False,
    model: SymbolicSystem | None = None,
) -> GenerationResult:
    """Emit the C folder for ``system`` (a SystemDescription) with the model ``options``
    (default ``SystemModelOptions()``); ``model``, if given, is that model already built (the
    bench passes one whose step functions it replaced). ``out_dir`` None renders without
    writing; a folder not written by multiarm is refused unless ``force``
    (``output.prepare_output``). The manifest
    lists the input files (``description_inputs``) and their digest with the options.
    ``runtime`` adds the control runtime's sources, ``example/main.c`` and their CMake targets
    (``embed``): a folder that embeds on its own.

    Long because it is the generator's pipeline in order (model, kernels, system functions, C,
    header, manifest), each step a call."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}")
    prefix = system.name if prefix is None else prefix  # an empty --prefix is an error
    _check_prefix(prefix)
    # refuse a bad folder before minutes of code generation
    out = prepare_output(out_dir, force) if out_dir is not None else None
    options = options or SystemModelOptions()
    _check_inertia(system, options)
    model_options = model_options_record(options)
    inputs = description_inputs(system)
    timings = {}
    t0 = time.perf_counter()
    _progress(f"[1/4] symbolic model of {system.name} (r = {system.r}, n = {system.n})", quiet)
    model = model or SymbolicSystem(system, options)
    timings["model_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    _progress(
        f"[2/4] CasADi code generation: {len(model.FUNCTIONS)} system functions, "
        f"{len(model.types)} arm type(s) x {len(ARM_KERNELS)} per-arm kernels",
        quiet,
    )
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
    keys = ("sz_arg", "sz_res", "sz_iw", "sz_w")
    work = {k: max(s.sizes[k] for s in specs) for k in keys}
    work_step = {k: max(s.sizes[k] for s in specs if s.step_work) for k in keys}
    ctx = {
        "prefix": prefix,
        "system": system.name,
        "r": system.r,
        "n": system.n,
        "terms": model.terms_size,
        "arm_terms": [at.step_terms_size for at in model.arm_type],
        "payload": model.payload_default,
        "payload_layout": model.PAYLOAD_LAYOUT,
        "gravity": np.asarray(system.gravity, dtype=float),
        "joints": system.joint_counts,
        "arm_types": [at.name for at in model.arm_type],
        "lower": np.concatenate([m.arm.lower for m in system.arms]),
        "upper": np.concatenate([m.arm.upper for m in system.arms]),
        "effort": np.concatenate([m.arm.effort for m in system.arms]),
        "jjt_bound": max(jacobian_gram_bound(m.arm) for m in system.arms),
        "velocity": np.concatenate([m.arm.velocity for m in system.arms]),
        "home": system.home,
        "bases": np.concatenate([m.base.ravel(order="F") for m in system.arms]),
        "runtime": runtime,
        "precision": precision,
        "specs": specs,
        "work": work,
        "work_step": work_step,
        "inputs": inputs,
        "description_sha256": description_digest(inputs, model_options),
        "model_options": model_options,
    }
    # The C that is compiled (the model, and the runtime's copy) is digested first, so that
    # the CMakeLists.txt can check it at configure time and the manifest can list every
    # digest, its own file excepted (README.md and example/main.c are the user's to read and
    # adapt: not digested).
    files = {f"{prefix}.h": render_header(ctx), f"{prefix}.c": render_source(ctx, clean)}
    if runtime:
        files.update(runtime_files())
    ctx["compiled_sha256"] = {name: sha256_text(text) for name, text in files.items()}
    files["CMakeLists.txt"] = render_cmake(ctx)
    cmake_sha = sha256_text(files["CMakeLists.txt"])
    ctx["file_sha256"] = {**ctx["compiled_sha256"], "CMakeLists.txt": cmake_sha}
    files["README.md"] = render_readme(ctx)
    if runtime:
        files["example/main.c"] = render_example(ctx)
        ctx["template_sha256"] = {"example/main.c": sha256_text(files["example/main.c"])}
    files["manifest.json"] = render_manifest(ctx)
    timings["render_s"] = time.perf_counter() - t2
    _check_names(files, prefix)
    if out is not None:
        _progress(f"[4/4] writing {len(files)} files to {out}", quiet)  # Ctrl-C checked
        write_output(out, files)
    timings["total_s"] = time.perf_counter() - t0
    return GenerationResult(out, files, timings)


def generate(
    system_name_or_path: str,
    out_dir: str | Path | None = None,
    prefix: str | None = None,
    precision: str = "double",
    quiet: bool = True,
    options: SystemModelOptions | None = None,
    force: bool = False,
    runtime: bool = False,
) -> GenerationResult:
    """Load a system (preset or TOML path) and emit its C folder (default generated/<name>)
    with the model ``options`` (default ``SystemModelOptions()``); ``force`` and ``runtime`` as
    in ``generate_system``."""
    system = load_system(system_name_or_path)
    if out_dir is None:
        out_dir = Path("generated") / system.name
    return generate_system(
        system, out_dir, prefix, precision, options, quiet=quiet, force=force, runtime=runtime
    )


# ---- CLI ------------------------------------------------------------------------------------


def _cmd_generate(args) -> int:
    try:
        options = SystemModelOptions(rotors=args.rotors, friction=args.friction)
        res = generate(
            args.system,
            args.output,
            args.prefix,
            args.precision,
            args.quiet,
            options,
            force=args.force,
            runtime=args.runtime,
        )
    except ValueError as exc:
        from ..description.fields import DescriptionError

        if isinstance(exc, DescriptionError):
            raise
        print(f"multiarm: error: {exc}", file=sys.stderr)
        return 2
    t = res.timings
    _progress(
        f"done in {t['total_s']:.1f} s (model {t['model_s']:.1f} s, CasADi "
        f"{t['casadi_s']:.1f} s, post-processing {t['render_s']:.1f} s): "
        + ", ".join(sorted(res.files)),
        args.quiet,
    )
    print(res.out_dir)
    return 0


def add_generate_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``multiarm generate`` on an argparse subparsers object."""
    p = subparsers.add_parser(
        "generate",
        help="emit the model of a system as embeddable C99",
        description="Emit the multi-arm model of SYSTEM as a folder of embeddable C99: "
        "<prefix>.h (typed API, dimension macros, precision switch), <prefix>.c, "
        "CMakeLists.txt (static library <prefix>::model), manifest.json and README.md; with "
        "--runtime also the control runtime and an example. The output "
        "is deterministic: generating twice gives identical files.",
        epilog="system presets: " + ", ".join(system_presets()) + ". Example: multiarm "
        "generate dual_puma560_rod --precision float -o build/rod_float",
    )
    p.add_argument(
        "system",
        metavar="SYSTEM",
        help="a system preset (e.g. dual_puma560_rod) or a system TOML file",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default=None,
        help="output folder (default: generated/<system name>)",
    )
    p.add_argument(
        "--prefix",
        metavar="NAME",
        default=None,
        help="C prefix of every external symbol and file name (default: the system name)",
    )
    p.add_argument(
        "--precision",
        choices=PRECISIONS,
        default="double",
        help="default real type of the emitted code (default: double); both remain "
        "selectable with -D<PREFIX>_SINGLE_PRECISION=0|1",
    )
    p.add_argument(
        "--friction",
        choices=FRICTION_MODES,
        default="none",
        help="joint friction of the descriptions in each E_i (default: none): exact "
        "(viscous + Coulomb with the sign of the joint velocity) or smooth (the Coulomb level "
        f"times tanh(qd / {SystemModelOptions().smooth_width:g} rad/s))",
    )
    p.add_argument(
        "--rotors",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="rotor inertia on the diagonal of each D_i (default: --rotors)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty folder that multiarm did not generate (its files of the "
        "same names are replaced)",
    )
    p.add_argument(
        "--runtime",
        action="store_true",
        help="a self-contained folder: add the control runtime's sources (runtime/), an "
        "example example/main.c and their CMake targets <prefix>::runtime, <prefix>_example",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=_cmd_generate)
    return p
