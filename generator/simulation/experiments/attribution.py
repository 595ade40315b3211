"""What a system's realistic-cell error is made of: the profile's effects and the controller's
parts switched one at a time (docs/puma_cell.md, the dual PUMA's internal wrench).

Every case is one closed-loop run (``closed_loop.simulate``) of ``track`` (the whole
experiment) or of ``rest`` (the track with its moves set to zero: the object held still; the
figures are taken after ``REST_SETTLE_S``) on ``PlantProfile.realistic()`` with ONE change to
the plant (a profile field) and/or to the controller (a field of the rule's gains,
``gain_rule.derive`` for the nominal realistic cell). Nothing else differs from a shipped run:
the same tare, payload identification, seeds and generated C.

``CASES`` lists them (name, group, the profile change, the gains change, the scene);
``attribution(system, plant)`` runs them in order (one at a time: a run is single-threaded
and the sweep is meant to be re-run rarely) and ``write`` puts the table in
``results/attribution/`` (attribution.md, attribution.json).
``python -m generator.simulation.experiments.attribution [--system S] [--plant P]
[--cases NAME ...] [--out DIR]`` does both; a full table is about 22 runs, 8 minutes on the
Pinocchio plant.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...description.system import SystemDescription, load_system
from ..control.gain_rule import derive
from ..control.gains import Gains
from ..plant.profile import PlantProfile, jsonable
from .closed_loop import simulate
from .metrics import compute
from .scenarios import Scenario, Track, reachable

REST = Track(line=(0.0, 0.0, 0.0), circle_radius=0.0, rotation_angle=0.0)
"""The track's timing with no moves: the object held at its start pose."""
REST_DURATION_S = 3.0
REST_SETTLE_S = 0.5
"""s: the start-up transient left out of the rest figures."""
KEPT = (
    "internal_force_rms_N",
    "internal_moment_rms_Nm",
    "position_rms_mm",
    "orientation_rms_deg",
    "saturated_steps",
    "faults",
)


def _same(x):
    return x


def _replace(part: str | None = None, **fields) -> Callable:
    """The change x -> x with ``fields`` replaced (in its sub-dataclass ``part`` if given)."""

    def change(x):
        if part is None:
            return dataclasses.replace(x, **fields)
        return dataclasses.replace(x, **{part: dataclasses.replace(getattr(x, part), **fields)})

    return change


def _observer_off_no_translational_kd(g: Gains) -> Gains:
    return dataclasses.replace(g, dob_hz=0.0, kd=(0.0, g.kd[1]))


@dataclass(frozen=True)
class Case:
    """One run: ``scene`` ("track" or "rest") on ``plant_change(realistic)`` under
    ``gains_change(the rule's gains)``."""

    name: str
    group: str
    plant_change: Callable[[PlantProfile], PlantProfile] = _same
    gains_change: Callable[[Gains], Gains] = _same
    scene: str = "track"


_FRICTION0 = _replace("mismatch", friction=0.0)

CASES: tuple[Case, ...] = (
    Case("nothing (shipped)", "shipped"),
    Case("encoders exact (θ, θ̇ from the plant)", "plant, one effect off", _replace(encoders=None)),
    Case(
        "no quantisation (velocity still estimated)",
        "plant, one effect off",
        _replace("encoders", resolution=0.0),
    ),
    Case("wrist sensors perfect", "plant, one effect off", _replace(sensors=None)),
    Case(
        "no link / object mismatch",
        "plant, one effect off",
        _replace("mismatch", object_mass=0.0, link_mass=0.0),
    ),
    Case("no delay", "plant, one effect off", _replace(delay=0)),
    Case("no torque limits", "plant, one effect off", _replace(torque_limit=None)),
    Case(
        "plant friction × 1 (the description's)",
        "plant, one effect off",
        _replace("mismatch", friction=1.0),
    ),
    Case("plant friction × 0", "plant, one effect off", _FRICTION0),
    Case("observer off, friction × 0", "controller", _FRICTION0, _replace(dob_hz=0.0)),
    Case("observer 1 Hz, friction × 0", "controller", _FRICTION0, _replace(dob_hz=1.0)),
    Case("observer 3 Hz, friction × 0", "controller", _FRICTION0, _replace(dob_hz=3.0)),
    Case("observer off", "controller", gains_change=_replace(dob_hz=0.0)),
    Case("observer 1 Hz", "controller", gains_change=_replace(dob_hz=1.0)),
    Case("shipped", "at rest", scene="rest"),
    Case("observer off", "at rest", gains_change=_replace(dob_hz=0.0), scene="rest"),
    Case("observer off, friction × 0", "at rest", _FRICTION0, _replace(dob_hz=0.0), "rest"),
    Case("observer 10 Hz, friction × 0", "at rest", _FRICTION0, scene="rest"),
    Case(
        "observer off, translational K_d 0",
        "at rest",
        gains_change=_observer_off_no_translational_kd,
        scene="rest",
    ),
    Case(
        "observer off, encoders exact",
        "at rest",
        _replace(encoders=None),
        _replace(dob_hz=0.0),
        "rest",
    ),
)
"""The table of docs/puma_cell.md."""


def _after(result: dict, t0: float) -> dict:
    """The time series of ``result`` from t ≥ t0 (scalars kept)."""
    t = np.asarray(result["t"])
    keep = t >= t0
    return {
        k: (v[keep] if np.ndim(v) >= 1 and np.shape(v)[0] == t.size else v)
        for k, v in result.items()
    }


def run_case(
    system: SystemDescription, case: Case, plant: str = "pinocchio", duration: float | None = None
) -> dict:
    """The metrics ``KEPT`` of one case (rest: after ``REST_SETTLE_S``); duration: simulated
    seconds (default the whole track, ``REST_DURATION_S`` at rest)."""
    profile = case.plant_change(PlantProfile.realistic())
    gains = case.gains_change(derive(system, "track", PlantProfile.realistic()).gains)
    if case.scene == "rest":
        scenario, duration = Scenario(system, REST), duration or REST_DURATION_S
    elif case.scene == "track":
        scenario = Scenario(system, reachable(system, "track")[0])
    else:
        raise ValueError(f"scene must be 'track' or 'rest', not {case.scene!r}")
    res, _ = simulate(system, scenario, gains, duration=duration, profile=profile, plant=plant)
    if case.scene == "rest":
        res = _after(res, REST_SETTLE_S)
    m = compute(res, scenario)
    return {k: float(m[k]) for k in KEPT}


def attribution(
    system: SystemDescription,
    plant: str = "pinocchio",
    cases: Sequence[Case] = CASES,
    progress: Callable[[str], None] | None = None,
) -> list[dict]:
    """One row per case: {"group", "case", "scene", metrics}."""
    rows = []
    for case in cases:
        m = run_case(system, case, plant)
        rows.append({"group": case.group, "case": case.name, "scene": case.scene, **m})
        if progress is not None:
            progress(
                f"{case.group}: {case.name}: {m['internal_force_rms_N']:.3g} N, "
                f"{m['internal_moment_rms_Nm']:.3g} N m, {m['position_rms_mm']:.3g} mm"
            )
    return rows


def table(rows: Sequence[dict]) -> str:
    """The rows as a Markdown table, grouped."""
    out = [
        "| case | internal force RMS (N) | internal moment RMS (N m) | position RMS (mm) |",
        "|---|---|---|---|",
    ]
    group = None
    for r in rows:
        if r["group"] != group:
            group = r["group"]
            out.append(f"| *{group}* | | | |")
        flags = "" if r["faults"] == 0 and r["saturated_steps"] == 0 else " (saturated/faults)"
        out.append(
            f"| {r['case']}{flags} | {r['internal_force_rms_N']:.3g} | "
            f"{r['internal_moment_rms_Nm']:.3g} | {r['position_rms_mm']:.3g} |"
        )
    return "\n".join(out) + "\n"


def write(rows: Sequence[dict], system: SystemDescription, plant: str, folder: Path) -> Path:
    """attribution.md and attribution.json into ``folder`` (named after the plant unless it
    is Pinocchio); the path of the Markdown file."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = "attribution" if plant == "pinocchio" else f"attribution_{plant}"
    head = (
        f"# Attribution on {system.name}, {plant} plant, realistic profile\n\n"
        "One change per row to `PlantProfile.realistic()` or to the rule's gains "
        "(`python -m generator.simulation.experiments.attribution`; docs/puma_cell.md). "
        "track: the whole "
        f"experiment; at rest: the object held still for {REST_DURATION_S:g} s, figures after "
        f"{REST_SETTLE_S:g} s.\n\n"
    )
    md = folder / f"{stem}.md"
    md.write_text(head + table(rows), encoding="utf-8")
    payload = {"system": system.name, "plant": plant, "rows": jsonable(list(rows))}
    (folder / f"{stem}.json").write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")
    return md


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m generator.simulation.experiments.attribution",
        description="Switch the realistic profile's effects and the controller's parts one at "
        "a time and tabulate the track's internal wrench (docs/puma_cell.md).",
    )
    p.add_argument("--system", default="dual_puma560_rod")
    p.add_argument("--plant", default="pinocchio", choices=("pinocchio", "mujoco"))
    p.add_argument("--cases", nargs="*", metavar="INDEX", type=int, default=None)
    p.add_argument("--out", default="results/attribution")
    args = p.parse_args(argv)
    system = load_system(args.system)
    chosen = CASES if args.cases is None else [CASES[i] for i in args.cases]
    rows = attribution(
        system, args.plant, chosen, progress=lambda s: print(s, file=sys.stderr, flush=True)
    )
    print(f"wrote {write(rows, system, args.plant, Path(args.out))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
