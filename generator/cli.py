"""The ``multiarm`` command."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from . import __version__, extras, interrupts
from .arguments import (
    generated_folder,
    nonnegative_int,
    output_file,
    positive_int,
    unit_fraction,
)
from .description.closure import MIN_CONDITIONING
from .description.fields import DescriptionError

SCALING_R_MAX = 64
"""Largest r of ``multiarm scaling`` (the ring of PUMAs builds in seconds per arm)."""
NEEDS = {
    "demo": "check",
    "check": "check",
    "view": "view",
    "simulate": "sim",
    "robustness": "sim",
    "gains": "sim",
}
"""Command -> the extra it needs (``generator.extras``), checked before it runs; the others
(``arms``, ``close``, ``generate``, ``scaling``, ``verdict``) run on the base install, but
``bench``, which checks its own (``bench.cli``: ``python -m generator.bench`` too). An
``example-robot-data:`` arm needs [robots], which loading it says."""


class Parser(argparse.ArgumentParser):
    """argparse's parser, with a usage error as one line (the problem, and where the usage is)
    instead of the usage block; subcommands' parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (usage: {self.prog} --help)\n")


def arm_count(text: str) -> int:
    r = positive_int(text)
    if r > SCALING_R_MAX:
        raise argparse.ArgumentTypeError(f"must be <= {SCALING_R_MAX}, got {r}")
    return r


def _cmd_arms(args) -> int:
    from .description.arm import load_arm, preset_names

    for name in preset_names():
        try:
            arm = load_arm(name)
        except DescriptionError as exc:  # a URDF arm of example-robot-data, without [robots]
            print(f"{name:<12} {exc.problem}")
            continue
        print(f"{name:<12} {arm.n} joints  {arm.source}")
    return 0


def _arm_report(name: str, samples: int, seed: int) -> tuple[list[str], float]:
    from .description.arm import load_arm
    from .model.accuracy import worse
    from .model.accuracy import worst as max_error
    from .model.symbolic_arm import ArmModelOptions, SymbolicArm, operation_count
    from .reference.agreement import agreement, header

    arm = load_arm(name)
    lines = []
    t0 = time.perf_counter()
    plain = SymbolicArm(arm, ArmModelOptions(friction="none"))
    build = time.perf_counter() - t0
    lines.append(
        f"{arm.name}: {arm.n} joints; symbolic build {build * 1e3:.0f} ms; D+E "
        f"{operation_count(plain.dynamics)} arithmetic operations "
        f"({plain.dynamics.n_instructions()} CasADi instructions), D "
        f"{operation_count(plain.mass_matrix)}, E {operation_count(plain.bias)}, "
        f"full bundle {operation_count(plain.bundle)}"
    )
    lines.append(header())
    worst = 0.0
    variants = [
        ("rotors, exact friction", ArmModelOptions(friction="exact")),
        ("rotors, smooth friction", ArmModelOptions(friction="smooth")),
        ("no rotors, no friction", ArmModelOptions(rotors=False)),
    ]
    for label, opts in variants:
        a = agreement(arm, opts, samples, seed, f"{arm.name} {label}")
        lines.append(a.row())
        lines.extend(a.non_finite())
        worst = worse(worst, max_error(a.max_error.values()))
    return lines, worst


def _cmd_demo(args) -> int:
    from .model.accuracy import worse

    print(
        "multiarm demo: per-arm symbolic model (CasADi) against Pinocchio, maximum relative "
        f"error over {args.samples} random states plus the named configurations"
    )
    worst = 0.0
    for name in ("puma560", "panda"):
        lines, w = _arm_report(name, args.samples, args.seed)
        print("\n".join(lines) + "\n")
        worst = worse(worst, w)
    ok = worst <= 1e-10  # False for NaN
    print(f"worst relative error {worst:.1e}: {'agrees' if ok else 'DISAGREES'} (tolerance 1e-10)")
    print(
        "\nmultiarm check dual_puma560_rod: the multi-arm model (paper §2-3) against "
        "Pinocchio's closed chain"
    )
    text, _, sys_ok = _check("dual_puma560_rod", max(1, args.samples // 4), args.seed)
    print(text)
    print()
    print(_scaling_table((1, 2, 3, 4, 8, 16)))
    c_ok = _demo_generated(args)
    return 0 if ok and sys_ok and c_ok else 1


def _demo_generated(args) -> bool:
    """Generate the dual-PUMA C into a scratch folder, compare it with the committed one,
    compile it and check the compiled functions against Pinocchio."""
    import filecmp
    import tempfile
    from pathlib import Path

    from .codegen.emit import generate
    from .resources import generated_dir

    print("\nmultiarm generate dual_puma560_rod: emitted C, compiled with gcc, against Pinocchio")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "dual_puma560_rod"
        generate("dual_puma560_rod", out)
        committed = generated_dir("dual_puma560_rod")
        if committed.is_dir():
            same = all(
                filecmp.cmp(out / f.name, f, shallow=False)
                for f in committed.iterdir()
                if f.is_file()
            )
            print(
                f"committed {committed} is "
                f"{'identical to a fresh generation' if same else 'STALE (run make generated)'}"
            )
        text, _, ok = _check("dual_puma560_rod", max(1, args.samples // 4), args.seed, str(out))
    print(text)
    return ok


def _check(
    system_name: str, samples: int, seed: int, generated: str | None = None
) -> tuple[str, dict, bool]:
    from .description.system import base_warnings, load_system
    from .reference.check import check_system, passed, table

    system = load_system(system_name)
    for line in base_warnings(system):
        print(f"multiarm check: {line}", file=sys.stderr)
    model = options = None
    if generated is not None:
        from .codegen.binding import load
        from .codegen.provenance import check_folder
        from .model.symbolic_system import SystemModelOptions

        manifest = check_folder(system, generated)
        model = load(generated)
        # the reference built as the folder's model was (e.g. --no-rotors: no rotor inertia)
        options = SystemModelOptions(**manifest.get("model_options", {}))
    errors = check_system(system, samples=samples, seed=seed, model=model, options=options)
    return table(system, errors, samples), errors, passed(errors)


def _check_or_fail(system_name: str, samples: int, seed: int, generated: str | None = None):
    """``_check``, or None after printing the one-line error when no state could be drawn."""
    from .codegen.provenance import GeneratedFolderError
    from .reference.check import SamplingError

    try:
        return _check(system_name, samples, seed, generated)
    except (SamplingError, GeneratedFolderError) as exc:
        print(f"multiarm: error: {exc}", file=sys.stderr)
        return None


def _scaling_table(counts) -> str:
    from .bench.scaling import model_cost

    cols = ("u", "Jdot_qdot", "H", "L", "sensor")
    lines = [
        "cost against r (ring of PUMA 560): build time and the arithmetic operations the "
        "emitted C of the main functions executes (executed_operation_count)",
        f"  {'r':>3} {'n':>4} {'build ms':>9} " + " ".join(f"{c:>10}" for c in cols),
    ]
    for r in counts:
        c = model_cost(r)
        lines.append(
            f"  {r:>3} {c['n']:>4} {c['build_s'] * 1e3:>9.0f} "
            + " ".join(f"{c[k]:>10}" for k in cols)
        )
    return "\n".join(lines)


def _cmd_scaling(args) -> int:
    print(_scaling_table(args.r))
    return 0


def _cmd_check(args) -> int:
    result = _check_or_fail(args.system, args.samples, args.seed, args.generated)
    if result is None:
        return 2
    text, errors, ok = result
    if args.generated:
        text = f"(compiled C of {args.generated})\n" + text
    if args.json:
        print(
            json.dumps(
                {
                    "system": args.system,
                    "samples": args.samples,
                    "seed": args.seed,
                    "redrawn": errors.redrawn,
                    "reference": errors.reference,
                    "max_relative_error": dict(errors),
                    "passed": ok,
                },
                indent=2,
            )
        )
    else:
        print(text)
    return 0 if ok else 1


def _cmd_close(args) -> int:
    from pathlib import Path

    from .description import closure
    from .description.system import base_warnings, load_partial_system, system_presets
    from .description.system_file import HEADER, write_closed_system
    from .files import NotOurs, check_ours

    partial = load_partial_system(args.partial)
    for line in base_warnings(partial.system):
        print(f"multiarm close: {line}", file=sys.stderr)
    source = Path(args.partial)
    if args.output is not None:
        out = Path(args.output)
    elif args.partial in system_presets():
        out = Path(f"{args.partial}.closed.toml")
    else:
        out = source.with_name(source.name.removesuffix(".toml") + ".closed.toml")
    if args.place_bases:
        closures = closure.place_bases(partial)
        reference = "[object] pose" if partial.system.object_pose is not None else "arm 0"
        method = [
            f"bases moved so that every grasp closes at the written homes; residual = the object "
            f"pose each arm implies against {reference}"
        ]
    else:
        inferred = closure.inferred_object_pose(partial)
        if inferred is not None:
            partial = closure.with_object_pose(partial, inferred)
        closures = closure.solve_homes(
            partial, seed=args.seed, min_conditioning=args.min_conditioning
        )
        method = [] if inferred is None else [closure.inferred_line(partial)]
        method += [
            "homes solved by inverse kinematics for the grasps at [object] pose, bases as "
            "written: each arm's given home refined onto its grasp if that passes, otherwise "
            f"the best-conditioned of {closure.STARTS} seeded starts that pass; passing is "
            f"{closure.criteria(args.min_conditioning)}",
            "residual = the object pose each arm implies against [object] pose",
        ]
    # File names only, so that the header does not depend on the machine.
    command = " ".join(
        ["multiarm close", source.name, "-o", out.name]
        + (["--place-bases"] if args.place_bases else ["--seed", str(args.seed)])
    )
    provenance = f"written by `{command}` (multiarm {__version__})"
    if source.is_file() and out.exists() and out.resolve() == source.resolve():
        print(
            f"multiarm close: error: -o {out} is the partial system it reads; write the closed "
            "system to another file",
            file=sys.stderr,
        )
        return 2
    try:
        check_ours(out, lambda head: head.startswith(HEADER.encode()), "multiarm close", args.force)
    except NotOurs as exc:
        print(f"multiarm close: error: {exc}", file=sys.stderr)
        return 2
    try:
        _, lines = write_closed_system(partial, closures, out, provenance, method)
    except OSError as exc:  # a full disk, no permission: the old file stays whole
        print(f"multiarm close: error: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    print("\n".join(lines[len(method) + 1 :]))
    return 0


def _cmd_view(args) -> int:
    from .description.system import load_system
    from .files import NotOurs
    from .view import save

    system = load_system(args.system)
    out = args.output or f"{system.name}.png"
    try:
        save(system, out, force=args.force, elev=args.elev, azim=args.azim)
    except NotOurs as exc:
        print(f"multiarm view: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


def _os_error(exc: OSError) -> str:
    """One line naming the path and the cause of an environment error."""
    cause = exc.strerror or str(exc) or type(exc).__name__
    paths = [p for p in (exc.filename, exc.filename2) if p is not None]
    return f"{' -> '.join(map(str, paths))}: {cause}" if paths else cause


def main(argv: list[str] | None = None) -> int:
    """The ``multiarm`` command: parse ``argv`` and run its subcommand; the exit status (130
    after a Ctrl-C at any point, the imports and parsing included)."""
    interrupts.install()
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("multiarm: interrupted", file=sys.stderr)
        return 130
    finally:
        interrupts.uninstall()


def _main(argv: list[str] | None) -> int:
    """``main`` inside its Ctrl-C guard.

    Long because it is the command's table of contents: every subcommand and its options are
    declared here in the order ``--help`` lists them; the work is in the ``_cmd_*`` functions."""
    parser = Parser(
        prog="multiarm",
        description="Symbolic models and embeddable C code for several arms holding one object.",
    )
    parser.add_argument("--version", action="version", version=f"multiarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("arms", help="list the arm presets")
    p.set_defaults(func=_cmd_arms)
    p = sub.add_parser(
        "demo", help="the main job: derive the models and show their agreement with Pinocchio"
    )
    p.add_argument(
        "--samples", type=positive_int, default=200, help="random states per arm (default 200)"
    )
    p.add_argument("--seed", type=nonnegative_int, default=0, help="random seed (default 0)")
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser(
        "check",
        help="compare a system's model with Pinocchio at random "
        "consistent states; exits non-zero above tolerance",
    )
    p.add_argument("system", help="system preset name or TOML path")
    p.add_argument("--samples", type=positive_int, default=20, help="random states (default 20)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--generated",
        metavar="DIR",
        type=generated_folder,
        help="check the compiled C of a generated folder instead of the symbolic model",
    )
    p.set_defaults(func=_cmd_check)
    p = sub.add_parser(
        "close",
        help="solve the homes (or move the bases) of a partial system file so that its grasps "
        "close, and write the closed system file",
    )
    p.add_argument("partial", help="partial system file (TOML; homes optional) or preset name")
    p.add_argument(
        "-o",
        "--output",
        metavar="OUT",
        type=output_file,
        help="the closed file (default PARTIAL.closed.toml)",
    )
    p.add_argument(
        "--place-bases",
        action="store_true",
        help="keep the given homes and move the bases instead of solving the homes",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace OUT even if multiarm close did not write it",
    )
    p.add_argument(
        "--seed", type=nonnegative_int, default=0, help="seed of the random starts (default 0)"
    )
    p.add_argument(
        "--min-conditioning",
        type=unit_fraction,
        default=MIN_CONDITIONING,
        metavar="C",
        help="least sigma_min/sigma_max of a solved home's hand Jacobian, in (0, 1] "
        f"(default {MIN_CONDITIONING:g})",
    )
    p.set_defaults(func=_cmd_close)
    p = sub.add_parser(
        "view", help="draw a system at home (arms, frames, object, grasps, contact) as a PNG"
    )
    p.add_argument("system", help="system preset name or TOML path (closed)")
    p.add_argument(
        "-o", "--output", metavar="FILE", type=output_file, help="the PNG (default SYSTEM.png)"
    )
    p.add_argument("--elev", type=float, default=25.0, help="view elevation, deg (default 25)")
    p.add_argument("--azim", type=float, default=-60.0, help="view azimuth, deg (default -60)")
    p.add_argument(
        "--force", action="store_true", help="replace FILE even if multiarm view did not write it"
    )
    p.set_defaults(func=_cmd_view)
    p = sub.add_parser("scaling", help="build time and operation counts of the model against r")
    p.add_argument(
        "r",
        type=arm_count,
        nargs="*",
        default=[1, 2, 3, 4, 8, 16],
        help=f"arm counts, 1 to {SCALING_R_MAX} (default 1 2 3 4 8 16)",
    )
    p.set_defaults(func=_cmd_scaling)
    from .codegen.emit import add_generate_parser

    add_generate_parser(sub)
    from .bench.cli import add_bench_parser

    add_bench_parser(sub)
    from .simulation.experiments.cli import add_robustness_parser, add_simulate_parser
    from .simulation.experiments.gains_cli import add_gains_parser
    from .simulation.experiments.verdict import add_verdict_parser

    add_simulate_parser(sub)
    add_robustness_parser(sub)
    add_verdict_parser(sub)
    add_gains_parser(sub)
    args = parser.parse_args(argv)
    from .codegen.output import OutputError
    from .codegen.provenance import GeneratedFolderError

    try:
        if args.command in NEEDS:
            extras.require(NEEDS[args.command], repr(args.command))
        status = args.func(args)
        if interrupts.interrupted():  # a Ctrl-C that a library swallowed: main says so
            raise KeyboardInterrupt
        return status
    except (DescriptionError, GeneratedFolderError, OutputError, extras.MissingExtra) as exc:
        print(f"multiarm: error: {exc}", file=sys.stderr)  # the user's input or install
        return 2
    except ModuleNotFoundError as exc:  # a module of an extra, deeper than NEEDS knows
        extra = extras.extra_of(exc.name or "")
        if extra is None:
            return _internal_error(args, exc)
        line = extras.missing_line(repr(args.command), extra, exc.name)
        print(f"multiarm: error: {line}", file=sys.stderr)
        return 2
    except OSError as exc:  # the machine's, not the tool's: a full disk, no permission, ...
        print(f"multiarm: error: {_os_error(exc)}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            f"multiarm: error: {args.command}: out of memory (a smaller run, or more memory)",
            file=sys.stderr,
        )
        return 2
    except Exception as exc:  # the last resort: a user never sees a traceback
        return _internal_error(args, exc)


def _internal_error(args, exc: Exception) -> int:
    """A bug's one line (exit 3); with MULTIARM_DEBUG set, the traceback instead."""
    if os.environ.get("MULTIARM_DEBUG"):
        raise exc
    where = f"{args.command}: " if getattr(args, "command", None) else ""
    print(
        f"multiarm: internal error: {where}{type(exc).__name__}: {str(exc)[:300]} "
        "(a bug: please report it; MULTIARM_DEBUG=1 shows the traceback)",
        file=sys.stderr,
    )
    return 3


if __name__ == "__main__":
    sys.exit(main())
