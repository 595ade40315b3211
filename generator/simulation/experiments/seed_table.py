"""The issue-25 target table: every target of every system, worst over seeds, with its margin.

One row per system × experiment × plant × period × design (``gain_rule.DESIGNS``): the
realistic profile of ``robustness.base_profile(seed)`` (its mismatch and sensor seeds) for each
seed, whole experiments, run by ``robustness.run_cases`` (the process pool of ``multiarm
robustness``). Each target shows the worst value over the seeds and its margin, 1 − worst /
limit (the issue asks ≥ 20 % on each); a row "meets" when every seed meets every target.

``python -m generator.simulation.experiments.seed_table [--systems A,B] [--experiments track,
press] [--plants pinocchio,mujoco] [--periods 0.007] [--designs rule,synthesis] [--seeds 5]
[--jobs N] [--out DIR]`` writes ``DIR/seeds.json`` after every finished row (a rerun keeps the
rows it finds and runs the others) and ``DIR/seeds.md``; default ``results/gains/seeds``.
A full track is 20-75 s of one core at 7 ms (the dual PUMA fastest, three arms slowest) and
up to five minutes at 1 ms.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ...files import replace_atomically
from ..control.gain_tables import VERSION
from . import robustness as rb

MARGIN = 0.2
"""The margin the issue asks of every target (1 − worst / limit)."""


def row_key(system: str, experiment: str, plant: str, period: float, design: str) -> str:
    """The row's name in seeds.json."""
    return f"{system}|{experiment}|{plant}|{1000 * period:g}ms|{design}"


def summarise(runs: list[dict]) -> dict:
    """A row from its runs (``run_case`` results, one per seed): per target the worst value,
    its limit and margin; whether every run was stable and met every target."""
    targets: dict[str, dict] = {}
    for r in runs:
        for t in r["targets"]:
            v = t["value"]
            v = math.inf if v is None or not math.isfinite(v) else float(v)
            row = targets.setdefault(t["name"], {"worst": -math.inf, "limit": t["limit"]})
            row["worst"] = max(row["worst"], v)
    for row in targets.values():
        lim = row["limit"]
        row["margin"] = (1.0 - row["worst"] / lim) if lim > 0 else None
    met = bool(runs) and all(r["stable"] and r["targets"] for r in runs)
    met = met and all(t["passed"] for r in runs for t in r["targets"])
    return {
        "seeds": [r["seed"] for r in runs],
        "stable": all(r["stable"] for r in runs),
        "met": met,
        "targets": targets,
        "values": [{t["name"]: t["value"] for t in r["targets"]} for r in runs],
    }


def _cell(row: dict, name: str) -> str:
    t = row["targets"].get(name)
    if t is None:
        return "—"
    worst, margin = t["worst"], t["margin"]
    if t["limit"] == 0:  # counts: saturated steps, faults
        return f"{worst:g}" if worst > 0 else "0"
    text = f"{worst:.3g} ({100 * margin:+.0f} %)"
    if margin < 0:
        return f"**{text}**"
    return text if margin >= MARGIN else f"*{text}*"


def markdown(table: dict) -> str:
    """seeds.md: one section per experiment, a row per system × plant × period × design."""
    lines = [
        "# Every target over seeds",
        "",
        "Realistic profile, whole experiments, worst value over the seeds (mismatch and sensor "
        f"seed) and its margin 1 − worst / limit: **bold** misses, *italic* meets with less "
        f"than the {100 * MARGIN:.0f} % margin the issue asks.",
    ]
    by_exp: dict[str, list[tuple[str, dict]]] = {}
    failed = {k: row["error"] for k, row in table.items() if "error" in row}
    for key, row in sorted(table.items()):
        if key in failed:
            continue
        by_exp.setdefault(key.split("|")[1], []).append((key, row))
    for exp, rows in by_exp.items():
        names = list(dict.fromkeys(n for _, row in rows for n in row["targets"]))
        lines += [
            "",
            f"## {exp}",
            "",
            "| system | plant | period | gains | seeds | " + " | ".join(names) + " | all met |",
            "|---" * (6 + len(names)) + "|",
        ]
        for key, row in rows:
            system, _, plant, period, design = key.split("|")
            cells = [_cell(row, n) for n in names]
            if "synthesis_version" in row:  # which search made the gains
                design += f" (version {row['synthesis_version']})"
            lines.append(
                f"| {system} | {plant} | {period} | {design} | {len(row['seeds'])} | "
                + " | ".join(cells)
                + f" | {'yes' if row['met'] else 'no'} |"
            )
    if failed:
        lines += ["", "Not run:", ""] + [f"- {k}: {why}" for k, why in sorted(failed.items())]
    return "\n".join(lines) + "\n"


def _write(table: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    replace_atomically(out / "seeds.json", (json.dumps(table, indent=1) + "\n").encode())
    replace_atomically(out / "seeds.md", markdown(table).encode())


def _synthesise_first(system: str, experiment: str, period: float) -> None:
    """The synthesis of a cell once in this process (cached), so that the workers find it."""
    from ...description.system import load_system
    from ..control.gain_rule import system_gains
    from ..plant.profile import PlantProfile
    from .scenarios import reference_path

    profile = rb.timed(PlantProfile.realistic(), period)
    s = load_system(system)
    path = reference_path(s, experiment)
    system_gains(s, experiment, profile, period, design="synthesis", path=path)


def run(args) -> dict:
    out = Path(args.out)
    try:
        table = json.loads((out / "seeds.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        table = {}
    from ...description.system import load_system

    for system in args.systems.split(","):
        name = load_system(system).name
        for exp in args.experiments.split(","):
            for period in (float(p) for p in args.periods.split(",")):
                for design in args.designs.split(","):
                    for plant in args.plants.split(","):
                        key = row_key(name, exp, plant, period, design)
                        if key in table:
                            continue
                        cases = [
                            rb.Case(exp, (), plant, args.duration, s, system, period, design=design)
                            for s in range(args.seeds)
                        ]
                        try:
                            if design == "synthesis":
                                _synthesise_first(system, exp, period)
                            table[key] = summarise(rb.run_cases(cases, jobs=args.jobs))
                            if design == "synthesis":  # which search made the row's gains
                                table[key]["synthesis_version"] = VERSION
                        except Exception as exc:  # a cell with no gains, or out of reach
                            table[key] = {"error": f"{type(exc).__name__}: {exc}"[:400]}
                        _write(table, out)
                        print(
                            f"{key}: {table[key].get('met', 'error')}", file=sys.stderr, flush=True
                        )
    _write(table, out)
    return table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--systems", default="dual_puma560_rod")
    ap.add_argument("--experiments", default="track,press")
    ap.add_argument("--plants", default="pinocchio,mujoco")
    ap.add_argument("--periods", default="0.007")
    ap.add_argument("--designs", default="rule,synthesis")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None, help="s per run (default whole)")
    ap.add_argument("--out", default="results/gains/seeds")
    run(ap.parse_args(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
