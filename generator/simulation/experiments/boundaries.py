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

SAMPLES = 31
"""Instants along the experiment at which the loop is frozen."""
GROWTH_FACTOR = 3.0
"""The strict predicate's growth factor (``experiments.robustness.GROWTH_FACTOR``)."""
TRANSIENT_S = 0.3
WINDOW_S = 1.0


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
    out = []
    for sp in speeds:
        loop = cell_loop(system, gains, dataclasses.replace(op, joint_speeds=tuple(sp)), cd=cd)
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


def boundary(
    system,
    gains,
    profile,
    experiment: str,
    axis: str,
    values: Sequence[float],
    period: float = lm.fl.T_S,
    duration: float | None = None,
) -> Boundary:
    """The predicted boundary of ``axis`` ("delay": extra samples; "grasp": factor on k_t and
    k_r) over ``values`` (from the nominal end) for ``experiment`` on ``profile`` at
    ``period``; ``duration`` the run's length for ``visible`` (default the experiment's)."""
    from .scenarios import experiment_by_name

    cd = lm.cell_directions(system)
    _, speeds = reference_speeds(system, experiment)
    pts = []
    for v in values:
        ex, gs = (int(v), 1.0) if axis == "delay" else (0, float(v))
        op = lm.Operating.of_profile(profile, period, ex, gs)
        lam = growth_rates(system, gains, op, speeds, cd)
        pts.append(Point(float(v), float(lam.mean()), float(lam.max())))
    d = duration if duration is not None else experiment_by_name(experiment).duration
    rate = visible_rate(d)
    return Boundary(
        axis,
        experiment,
        _last(pts, lambda p: p.growth < 0.0),
        _last(pts, lambda p: p.growth < rate),
        rate,
        tuple(pts),
    )


__all__ = [
    "Boundary",
    "Point",
    "boundary",
    "growth_rates",
    "reference_speeds",
    "visible_rate",
]
