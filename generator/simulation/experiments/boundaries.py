"""Stability boundaries the loop model predicts, along a whole experiment.

One concept: how fast a disturbance grows in the cell over an experiment, from the loop model
(``cell_model.CellLoop``) frozen at the experiment's operating points, and the boundaries in
extra delay and grasp stiffness that follow — the numbers ``multiarm robustness`` confirms by
full-length simulation (``tests/test_boundaries.py``).

Frozen-time growth
    The plant's Coulomb friction is smooth (b θ̇ + c tanh(θ̇/w), w = 0.05 rad/s): its slope,
    the damping a small oscillation sees, is c/w at rest and vanishes at speed. Along the
    experiment's reference (``reference_speeds``: the joints' speeds from the inverse
    kinematics of the desired object motion at ``SAMPLES`` instants) the loop is built at each
    instant's slopes, and its spectral radius ρ_k gives the instantaneous growth rate
    λ_k = ln ρ_k / T (1/s). The experiment's growth is their mean λ̄ (the frozen-time
    approximation of the largest Lyapunov exponent; valid when the slopes change slowly
    against the loop's modes, which the experiments' quintic moves do).
    λ̄ < 0: asymptotically stable (the boundary a user should rely on).
Visible within a run
    A strict stability predicate (``robustness.stability``) flags a run whose
    last window's RMS exceeds ``GROWTH_FACTOR`` times the median window's. An oscillation
    growing as e^{λ̄ t} over a run of D seconds after the transient gives that ratio
    e^{λ̄ (D − W)/2} (the last window's centre D − W/2 against the median window's, D/2), so
    a run shows the growth when λ̄ > 2 ln(GROWTH_FACTOR)/(D − W): 0.25 /s on the 10 s track,
    1.3 /s on the 3 s press. ``visible_boundary`` uses that threshold: it is the boundary a
    full-length run of that experiment can confirm; between the two, the cell is unstable
    but too slowly to show within the experiment.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control import loop_model as lm
from ..control.cell_model import cell_loop
from .robustness import GROWTH_FACTOR, TRANSIENT_S, WINDOW_S

SAMPLES = 31
"""Instants along the experiment at which the loop is frozen."""


def reference_speeds(system, experiment, samples: int = SAMPLES) -> tuple[np.ndarray, list]:
    """(t, per instant the per-arm θ̇ of the reference) along ``experiment`` (a name or a
    config, moves scaled as ``scenarios.reachable`` scales them)."""
    from ...reference.closed_chain import state_from_object
    from .scenarios import Scenario, reachable

    sc = Scenario(system, reachable(system, experiment)[0])
    ts = np.linspace(0.0, sc.duration, samples)
    q, speeds = None, []
    for t in ts:
        m = sc.motion(float(t))
        st = state_from_object(system, m.T, m.twist, q_start=q)
        q = st.q
        speeds.append(tuple(np.asarray(x, dtype=float) for x in system.split(st.qd)))
    return ts, speeds


def growth_rates(system, gains, op: lm.Operating, speeds: Sequence, cd=None) -> np.ndarray:
    """λ_k = ln ρ_k / T (1/s) of the cell loop at each instant's joint speeds."""
    cd = cd or lm.cell_directions(system)
    out, law = [], None
    for sp in speeds:
        opk = dataclasses.replace(op, joint_speeds=tuple(sp))
        loop = cell_loop(system, gains, opk, cd=cd, controller=law)
        law = loop.controller_matrices()  # the law does not change with the friction
        out.append(math.log(loop.radius()) / op.T)
    return np.asarray(out)


def visible_rate(duration: float) -> float:
    """1/s: the mean growth a run of ``duration`` s shows to the strict predicate."""
    span = duration - TRANSIENT_S - WINDOW_S
    return 2.0 * math.log(GROWTH_FACTOR) / span if span > 0 else math.inf


@dataclass(frozen=True)
class Point:
    """One grid point: its value, the mean growth λ̄ and the instants' largest λ."""

    value: float
    growth: float
    peak: float

    @property
    def stable(self) -> bool:
        return self.growth < 0.0


@dataclass(frozen=True)
class Boundary:
    """A predicted boundary along one axis: the last value from the nominal end with λ̄ < 0
    (``asymptotic``) and with λ̄ below ``visible_rate`` (``visible``), None when the first
    point already fails; ``points`` every grid point."""

    axis: str
    experiment: str
    asymptotic: float | None
    visible: float | None
    rate: float
    points: tuple

    def record(self) -> dict:
        return {
            "axis": self.axis,
            "experiment": self.experiment,
            "asymptotic": self.asymptotic,
            "visible": self.visible,
            "visible_rate_per_s": self.rate,
            "points": [dataclasses.asdict(p) for p in self.points],
        }


def _last(points: Sequence[Point], ok) -> float | None:
    last = None
    for p in points:
        if not ok(p):
            break
        last = p.value
    return last


def operating(profile, plant: str, period: float, extra_delay: int, grasp_scale: float, system):
    """The loop model's operating point for a case of the robustness grid on ``plant``: the
    profile's spring on the Pinocchio plant, the soft weld's measured stiffness on MuJoCo
    (``plant.mujoco_weld``; its grasp is not the profile's spring)."""
    stiffness = None
    if plant == "mujoco":
        from ..plant.mujoco_weld import weld_stiffness

        g = profile.grasp
        scaled = dataclasses.replace(g, k_t=g.k_t * grasp_scale, k_r=g.k_r * grasp_scale)
        stiffness = weld_stiffness(system, scaled)
    return lm.Operating.of_profile(profile, period, extra_delay, grasp_scale, stiffness)


def boundary(
    system,
    gains,
    profile,
    experiment: str,
    axis: str,
    values: Sequence[float],
    period: float = lm.fl.T_S,
    duration: float | None = None,
    plant: str = "pinocchio",
) -> Boundary:
    """The predicted boundary of ``axis`` ("delay": extra samples; "grasp": factor on k_t and
    k_r) over ``values`` (from the nominal end) for ``experiment`` on ``profile`` at
    ``period`` for ``plant``; ``duration`` the run's length for ``visible`` (default the
    experiment's). The grid stops at the first point past the visible rate (the point just
    past the boundary is computed, the harsher ones are not needed)."""
    from .scenarios import experiment_by_name

    cd = lm.cell_directions(system)
    _, speeds = reference_speeds(system, experiment)
    d = duration if duration is not None else experiment_by_name(experiment).duration
    rate = visible_rate(d)
    pts = []
    for v in values:
        ex, gs = (int(v), 1.0) if axis == "delay" else (0, float(v))
        op = operating(profile, plant, period, ex, gs, system)
        lam = growth_rates(system, gains, op, speeds, cd)
        pts.append(Point(float(v), float(lam.mean()), float(lam.max())))
        if pts[-1].growth >= rate:
            break
    return Boundary(
        axis,
        experiment,
        _last(pts, lambda p: p.stable),
        _last(pts, lambda p: p.growth < rate),
        rate,
        tuple(pts),
    )


__all__ = [
    "Boundary",
    "Point",
    "boundary",
    "growth_rates",
    "operating",
    "reference_speeds",
    "visible_rate",
]


# --------------------------------------------------------------------------------------------
# Predicted against simulated: results/robustness/boundaries

SYSTEMS = ("dual_puma560_rod", "dual_panda_rod", "triple_puma560_plate")
PLANTS = ("pinocchio", "mujoco")
AXES = ("delay", "grasp")


def simulated_margin(report: dict, axis: str, experiment: str) -> dict:
    """The full-length runs' margin of ``axis`` on ``experiment`` from a robustness grid
    report (``robustness.run_grid``): {"margin", "qualifier", "text"}."""
    return report["margins"][axis]["experiments"][experiment]


def compare(report: dict, plant: str, system=None, profile=None) -> list[dict]:
    """Per experiment and axis of a grid report: the predicted and the simulated boundary and
    their distance in grid steps (None when the simulated grid has no boundary and the
    prediction is inside the grid's last point, i.e. both stable over the whole grid)."""
    from ...description.system import load_system
    from ..control.gain_rule import system_gains
    from ..plant.profile import PlantProfile

    system = system or load_system(report["system"])
    profile = profile or PlantProfile.realistic(seed=int(report.get("seed", 0)))
    period = float(report.get("period_s", lm.fl.T_S))
    rows = []
    for axis in AXES:
        values = report["margins"][axis]["values"]
        for exp in report["margins"][axis]["experiments"]:
            sim = simulated_margin(report, axis, exp)
            gains = system_gains(system, exp, PlantProfile.realistic(), period)
            b = boundary(system, gains, profile, exp, axis, values, period, plant=plant)
            steps = _steps(values, b.visible, sim)
            rows.append(
                {
                    "system": system.name,
                    "plant": plant,
                    "experiment": exp,
                    "axis": axis,
                    "values": values,
                    "predicted": b.record(),
                    "simulated": sim,
                    "steps_apart": steps,
                }
            )
    return rows


def _steps(values, predicted, sim) -> int | None:
    """Grid steps between the predicted (visible) boundary and the simulated margin; a
    simulated ">=" (stable over the grid) against a prediction at the last point is 0."""
    index = {float(v): i for i, v in enumerate(values)}
    if predicted is None or sim.get("margin") is None:
        return None if (predicted is None) != (sim.get("margin") is None) else 0
    return abs(index[float(predicted)] - index[float(sim["margin"])])


def markdown(rows: list[dict]) -> str:
    head = (
        "# Predicted and simulated stability boundaries\n\n"
        "`python -m generator.simulation.experiments.boundaries`: the loop model "
        "(`control.cell_model`, frozen along each experiment's reference: "
        "`experiments.boundaries`) against the full-length runs of `multiarm robustness "
        "--axes delay,grasp` (strict predicate), realistic profile, gains of the nominal "
        "cell. delay: extra samples on top of the profile's one; grasp: factor on k_t and "
        "k_r. Predicted: the last grid value whose mean growth stays below what the run can "
        "show (its visible rate); asymptotic: below zero.\n\n"
        "| system | plant | experiment | axis | predicted (asymptotic) | simulated "
        "| steps apart |\n|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        p = r["predicted"]
        lines.append(
            f"| {r['system']} | {r['plant']} | {r['experiment']} | {r['axis']} | "
            f"{_fmt(p['visible'])} ({_fmt(p['asymptotic'])}) | {r['simulated']['text']} | "
            f"{'—' if r['steps_apart'] is None else r['steps_apart']} |"
        )
    return head + "\n".join(lines) + "\n"


def _fmt(x) -> str:
    return "none" if x is None else f"{x:g}"


def main(argv: list[str] | None = None) -> int:
    """Write DIR/predicted.json and DIR/boundaries.md from the grid reports
    DIR/<system>.<plant>/margins.json (``--run``: run the missing ones first)."""
    import argparse
    import json
    from pathlib import Path

    from ...files import replace_atomically
    from . import robustness as rb

    ap = argparse.ArgumentParser(prog="python -m generator.simulation.experiments.boundaries")
    ap.add_argument("--out", default="results/robustness/boundaries")
    ap.add_argument("--run", action="store_true", help="run the missing grid reports")
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args(argv)
    out = Path(args.out)
    rows = []
    for name in SYSTEMS:
        for plant in PLANTS:
            folder = out / f"{name}.{plant}"
            path = folder / "margins.json"
            if not path.exists() and args.run:
                report = rb.run_grid(plant=plant, system=name, axis_names=AXES, jobs=args.jobs)
                rb.write_grid(report, folder)
            if not path.exists():
                print(f"boundaries: no {path} (run with --run)")
                continue
            rows += compare(json.loads(path.read_text()), plant)
    replace_atomically(out / "predicted.json", (json.dumps(rows, indent=1) + "\n").encode())
    replace_atomically(out / "boundaries.md", markdown(rows).encode())
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
