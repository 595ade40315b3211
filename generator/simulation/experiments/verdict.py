"""``multiarm verdict``: every target of a set of ``multiarm simulate`` runs, one table per system ×
plant × experiment, then one line — all targets met, or which are not — and exit status 1 if any
is not (``make demo`` ends with it).

It reads the ``metrics.json`` files ``simulate`` wrote (under DIR/results/<system>/*/, the
folders ``simulate`` names by default, or DIR/*/ and DIR/*/*/), never re-runs anything: the
verdict is on the runs that were made. A folder whose metrics.json is not ``simulate``'s is
skipped with a line saying so.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Run:
    """One run's targets, from its metrics.json."""

    folder: Path
    system: str
    plant: str
    profile: str
    experiment: str
    targets: list[dict]

    @property
    def title(self) -> str:
        return f"{self.system} · {self.plant} · {self.profile} · {self.experiment}"

    @property
    def failed(self) -> list[dict]:
        return [t for t in self.targets if not t.get("passed")]


def read_run(path: Path) -> Run | None:
    """The run of a metrics.json, None when it is not one ``simulate`` wrote (no targets)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("targets"), list):
        return None
    system = data.get("system") or {}
    profile = data.get("plant_profile") or {}
    return Run(
        folder=path.parent,
        system=str(system.get("name", "?")) if isinstance(system, dict) else str(system),
        plant=str(data.get("plant", "?")),
        profile=str(profile.get("name", "?")) if isinstance(profile, dict) else str(profile),
        experiment=str(data.get("experiment", path.parent.name)),
        targets=[t for t in data["targets"] if isinstance(t, dict)],
    )


def collect(folder: Path) -> tuple[list[Run], list[Path]]:
    """(runs, skipped): every DIR/results/*/*/metrics.json, DIR/*/metrics.json and
    DIR/*/*/metrics.json, sorted."""
    paths = sorted(
        {
            *folder.glob("results/*/*/metrics.json"),
            *folder.glob("*/metrics.json"),
            *folder.glob("*/*/metrics.json"),
        }
    )
    runs, skipped = [], []
    for p in paths:
        run = read_run(p)
        (runs.append(run) if run is not None else skipped.append(p))
    runs.sort(key=lambda r: (r.system, r.plant, r.profile, r.experiment))
    return runs, skipped


def _value(t: dict) -> str:
    v = t.get("value")
    return "not evaluated" if not isinstance(v, (int, float)) or v != v else f"{v:.4g}"


def report(runs: list[Run]) -> tuple[str, int]:
    """(text, failures): the tables and the final line."""
    lines, failures, total = [], 0, 0
    for run in runs:
        lines.append(f"{run.title}  ({run.folder})")
        for t in run.targets:
            total += 1
            ok = bool(t.get("passed"))
            failures += not ok
            text = str(t.get("text", t.get("name", "?")))
            limit = t.get("limit")
            lines.append(
                f"  {'PASS' if ok else 'FAIL'}  {text:<52} {_value(t):>13}  (limit {limit:g})"
                if isinstance(limit, (int, float))
                else f"  {'PASS' if ok else 'FAIL'}  {text:<52} {_value(t):>13}"
            )
    if not runs:
        lines.append("verdict: no simulate runs found")
        return "\n".join(lines), 1
    if failures == 0:
        lines.append(f"verdict: all {total} targets of {len(runs)} runs met")
    else:
        missed = [
            f"{r.title}: {', '.join(t.get('name', '?') for t in r.failed)}"
            for r in runs
            if r.failed
        ]
        lines.append(
            f"verdict: {failures} of {total} targets not met, in {len(missed)} of {len(runs)} runs"
        )
        lines.extend(f"  not met: {m}" for m in missed)
    return "\n".join(lines), failures


def _cmd_verdict(args) -> int:
    folder = Path(args.folder)
    if not folder.is_dir():
        print(f"multiarm verdict: {folder} is not a folder")
        return 2
    runs, skipped = collect(folder)
    for p in skipped:
        print(f"(skipped {p}: not a metrics.json of multiarm simulate)")
    text, failures = report(runs)
    print(text)
    return 0 if runs and failures == 0 else 1


def add_verdict_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "verdict",
        help="every target of the simulate runs in a folder, and one line: met or not",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "folder",
        nargs="?",
        default=".",
        help="where the runs are: DIR/results/<system>/<run>/metrics.json, DIR/<run>/metrics.json "
        "or DIR/*/<run>/metrics.json (default .)",
    )
    p.set_defaults(func=_cmd_verdict)
    return p


__all__ = ["Run", "add_verdict_parser", "collect", "read_run", "report"]
