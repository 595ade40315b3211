"""What the paper's cell needs for its targets: the dual PUMA's full-length runs over the
combinations of what the controller knows of the joints' friction and what hardware it runs on
(``python -m generator.simulation.experiments.design_space [--out DIR] [--plants ...]``; ``make
results`` does not run it: about an hour on two cores).

Axes: friction knowledge (``gains.FRICTION`` but "none": described, identified, exact), encoder
resolution (1e-4, 1e-5 rad), control period (7, 2, 1 ms); plants Pinocchio and MuJoCo; the
realistic profile otherwise (friction × 2 unknown to the controller, 1 sample of delay, the
wrist sensors' noise and bias). Each point runs the track and the press in full and records the
internal wrench RMS (track), the press's hold RMS and the position RMS. Link-side joint torque
sensing (``SENSING``: off, on; the runtime's joint torque loop on the plants' τ_s) is an axis
the sweep runs only when asked (``--joint-torque-sensing on|both``; default off: the table of
results/hardware/, whose runs predate it, and the same hour of runs); its points' files end in
``_jts``, and the table gets a sensing column when any point has it on.

Writes DIR/design_space.json (every run's metrics), DIR/design_space.md (the table) and
DIR/design_space.png (internal force RMS per point, both plants). Each run is kept as it ends in
DIR/runs/<point>.json, and a run whose file is there is not run again: an interrupted sweep goes
on where it stopped."""

from __future__ import annotations

import argparse
import itertools
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ...files import replace_atomically

KNOWLEDGE = ("described", "identified", "exact")
RESOLUTIONS = (1.0e-4, 1.0e-5)
PERIODS = (0.007, 0.002, 0.001)
SENSING = (False, True)
"""The joint torque sensing axis: off, on."""
DEFAULT_SENSING = (False,)
"""What the sweep runs unless asked (the committed table's points)."""
PLANTS = ("pinocchio", "mujoco")
EXPERIMENTS = ("track", "press")
KEYS = (
    "position_rms_mm",
    "internal_force_rms_N",
    "internal_moment_rms_Nm",
    "contact_hold_mean_abs_N",
    "contact_hold_rms_N",
    "saturated_steps",
    "faults",
)


def run_point(point: dict) -> dict:
    """One full-length run of ``point`` (experiment, plant, friction, resolution, period and
    sensing, off when the point does not say)."""
    import numpy as np

    from ...description.system import load_system
    from ..control.gain_rule import derive
    from ..plant.hardware import Hardware
    from ..plant.profile import PlantProfile
    from . import metrics as mt
    from .closed_loop import cell_for, simulate_cell
    from .scenarios import Scenario, experiment_by_name, reachable

    start = time.perf_counter()
    system = load_system("dual_puma560_rod")
    hw = Hardware(
        "point",
        point["period"],
        point["resolution"],
        joint_torque_sensing=bool(point.get("sensing", False)),
    )
    profile = hw.applied(PlantProfile.realistic())
    exp = point["experiment"]
    config, _ = reachable(system, experiment_by_name(exp))
    scenario = Scenario(system, config)
    rule = derive(system, exp, profile, period=hw.period)
    cell = cell_for(
        system, exp, profile=profile, gains=rule.gains, plant=point["plant"], dt_ctrl=hw.period
    )
    with np.errstate(all="ignore"):
        res, ctrl = simulate_cell(cell, scenario, friction=point["friction"])
    m = mt.compute(res, scenario)
    out = dict(point, wall_s=time.perf_counter() - start)
    out["metrics"] = {k: float(m[k]) for k in KEYS if k in m}
    est = ctrl.preparation.get("friction")
    out["friction_refused"] = None if est is None else est["refused"]
    return out


def points(
    plants=PLANTS,
    sensing=DEFAULT_SENSING,
    knowledge=KNOWLEDGE,
    resolutions=RESOLUTIONS,
    periods=PERIODS,
) -> list[dict]:
    """Every combination of the given axes (module docstring), press and track each."""
    return [
        dict(experiment=e, plant=p, friction=f, resolution=r, period=t, sensing=s)
        for p, s, f, r, t, e in itertools.product(
            plants, sensing, knowledge, resolutions, periods, EXPERIMENTS
        )
    ]


def point_name(point: dict) -> str:
    """The file name of a point's run."""
    return (
        f"{point['experiment']}_{point['plant']}_{point['friction']}_"
        f"{point['resolution']:.0e}_{point['period'] * 1e3:g}ms"
        + ("_jts" if point.get("sensing") else "")
        + ".json"
    )


def _row(runs: list[dict], plant, friction, res, period, sensing=None) -> str:
    """One table row; sensing None: the table has no sensing column (its points are off)."""

    def get(exp, key):
        want = (exp, plant, friction, res, period, bool(sensing))
        for r in runs:
            if (
                r["experiment"],
                r["plant"],
                r["friction"],
                r["resolution"],
                r["period"],
                bool(r.get("sensing", False)),
            ) == want:
                return r["metrics"].get(key, float("nan"))
        return float("nan")

    column = "" if sensing is None else f"{'on' if sensing else 'off'} | "
    return (
        f"| {plant} | {column}{friction} | {res:g} | {period * 1e3:g} | "
        f"{get('track', 'position_rms_mm'):.2f} | {get('track', 'internal_force_rms_N'):.2f} | "
        f"{get('track', 'internal_moment_rms_Nm'):.3f} | {get('press', 'contact_hold_rms_N'):.2f} |"
    )


def markdown(runs: list[dict]) -> str:
    """The table of every point (track position and internal wrench RMS, press hold RMS)."""
    lines = [
        "# The paper's cell: friction knowledge × hardware (dual PUMA, realistic profile)",
        "",
        "Full-length runs (track 10 s, press 3 s); friction × 2 in the plant. Targets: track "
        "≤ 1 mm, internal force ≤ 1 N, moment ≤ 0.1 N m (the paper's hardware: 1.5 N, "
        "0.3 N m); press RMS ≤ 0.5 N.",
        "",
    ]
    sensings = sorted({bool(r.get("sensing", False)) for r in runs})
    column = sensings != [False]  # the sensing column only where a point has it on
    lines += [
        "| plant | "
        + ("joint torque sensing | " if column else "")
        + "friction | encoder (rad) | period (ms) | track position (mm) | internal force "
        "(N) | internal moment (N m) | press RMS (N) |",
        "|---|---|---|---|---|---|---|---|" + ("---|" if column else ""),
    ]
    plants = sorted({r["plant"] for r in runs}, key=PLANTS.index)
    have = {
        (r["plant"], bool(r.get("sensing", False)), r["friction"], r["resolution"], r["period"])
        for r in runs
    }
    for key in itertools.product(plants, sensings, KNOWLEDGE, RESOLUTIONS, PERIODS):
        if key in have:  # a point of an axis a sweep did not run has no row
            p, s, f, r, t = key
            lines.append(_row(runs, p, f, r, t, s if column else None))
    return "\n".join(lines) + "\n"


def plot(runs: list[dict], path: Path) -> None:
    """Internal force RMS per point, one bar group per plant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    track = [r for r in runs if r["experiment"] == "track"]
    plants = sorted({r["plant"] for r in track}, key=PLANTS.index)
    fig, axes = plt.subplots(len(plants), 1, figsize=(11, 3.2 * len(plants)), squeeze=False)
    for ax, p in zip(axes[:, 0], plants, strict=True):
        rows = [r for r in track if r["plant"] == p]
        rows.sort(
            key=lambda r: (
                bool(r.get("sensing", False)),
                KNOWLEDGE.index(r["friction"]),
                -r["resolution"],
                -r["period"],
            )
        )
        labels = [
            f"{r['friction'][:5]}\n{r['resolution']:.0e}\n{r['period'] * 1e3:g} ms"
            + ("\njts" if r.get("sensing") else "")
            for r in rows
        ]
        ax.bar(range(len(rows)), [r["metrics"]["internal_force_rms_N"] for r in rows])
        ax.axhline(1.0, color="k", lw=0.8, ls="--", label="target 1 N")
        ax.axhline(1.5, color="0.5", lw=0.8, ls=":", label="paper hardware 1.5 N")
        ax.set_xticks(range(len(rows)), labels, fontsize=7)
        ax.set_ylabel("internal force RMS (N)")
        ax.set_title(f"dual PUMA, full track, {p}")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="results/hardware")
    p.add_argument("--plants", nargs="+", choices=PLANTS, default=list(PLANTS))
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument(
        "--joint-torque-sensing",
        choices=("off", "on", "both"),
        default="off",
        help="the sensing axis: off (default, the committed table's points), on, or both",
    )
    p.add_argument("--knowledge", nargs="+", choices=KNOWLEDGE, default=list(KNOWLEDGE))
    p.add_argument("--resolutions", nargs="+", type=float, default=list(RESOLUTIONS))
    p.add_argument("--periods", nargs="+", type=float, default=list(PERIODS), help="seconds")
    args = p.parse_args(argv)
    out = Path(args.out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    sensing = {"off": (False,), "on": (True,), "both": SENSING}[args.joint_torque_sensing]
    every = points(args.plants, sensing, args.knowledge, args.resolutions, args.periods)
    todo = [p for p in every if not (out / "runs" / point_name(p)).is_file()]
    print(f"{len(every) - len(todo)} of {len(every)} runs kept from {out / 'runs'}", flush=True)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for k, r in enumerate(pool.map(run_point, todo), 1):
            replace_atomically(out / "runs" / point_name(r), json.dumps(r, indent=1).encode())
            print(f"[{k}/{len(todo)}] {json.dumps(r)}", flush=True)
    # the table: every run kept in runs/ on the whole grid (earlier sweeps' axes included)
    grid = points(PLANTS, SENSING)
    kept = [out / "runs" / point_name(p) for p in grid]
    runs = [json.loads(f.read_text(encoding="utf-8")) for f in kept if f.is_file()]
    replace_atomically(out / "design_space.json", json.dumps(runs, indent=1).encode())
    replace_atomically(out / "design_space.md", markdown(runs).encode())
    tmp = out / "design_space.partial.png"
    plot(runs, tmp)
    tmp.replace(out / "design_space.png")
    print(markdown(runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
