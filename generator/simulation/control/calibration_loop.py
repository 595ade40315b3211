"""The friction calibration's loop, and the disturbance observer's bandwidth the loop model
gives it.

During the calibration (``experiments.calibration``) every object direction is position
controlled, the force terms are off and the joints' friction is not yet known: the
disturbance observer is what makes the joints follow the reference whose velocity is the fit's
regressor, so its bandwidth should be as high as the loop allows. How high that is depends on
the arms: a fixed 10 Hz (the dual PUMA's) scaled by the grasp-mode ratio made the UR5 pair's
and the UR10 + Jaco plate's calibration loops unstable on the realistic cell (108 faulted steps
on the UR5 pair), where the loop model (``cell_model.CellLoop``: delay, encoders, velocity
estimator, wrist filter, observer, grasp compliance, friction) puts the boundary at about
6 Hz.

``observer_boundary`` finds the bandwidth at which the calibration's cell loop turns unstable
(its closed loop's spectral radius reaches 1) by bisection; ``calibration_observer_hz`` takes
half of it (a factor-2 margin on the one parameter chosen here: the 6 dB of the design's gain
floors), at most ``OBSERVER_MAX_HZ``."""

from __future__ import annotations

import dataclasses

from .cell_model import cell_loop
from .gains import Gains
from .loop_model import Operating, cell_directions

OBSERVER_MAX_HZ = 10.0
"""Hz: the calibration observer's ceiling (the reference cell's, whose calibration the
friction-identification tests validate against the plant's friction)."""
OBSERVER_MARGIN = 2.0
"""The boundary divided by this is the bandwidth used (a 6 dB margin on it)."""
SEARCH_TOP_HZ = 4.0 * OBSERVER_MAX_HZ
"""Hz: the bisection's upper end; a loop still stable there has its boundary reported as
this (the ceiling applies long before)."""
SEARCH_STEPS = 7
"""Bisection steps: the boundary to 40 / 2^7 ≈ 0.3 Hz."""


class CalibrationLoopError(ValueError):
    """The loop model predicts the calibration's loop unstable even without the observer."""


def calibration_gains(gains: Gains, dob_hz: float) -> Gains:
    """The run's gains as the calibration uses them: no force terms, every object direction
    position controlled, the observer at ``dob_hz``."""
    return dataclasses.replace(gains.without_force_terms(), s_e=(1,) * 6, dob_hz=float(dob_hz))


def observer_boundary(system, gains: Gains, profile, period: float) -> float:
    """Hz: the smallest observer bandwidth (to SEARCH_TOP_HZ / 2^SEARCH_STEPS) at which the
    calibration's cell loop on ``profile`` at ``period`` is unstable; SEARCH_TOP_HZ when it is
    stable up to there. ``CalibrationLoopError`` when it is unstable without the observer."""
    cd = cell_directions(system)
    op = Operating.of_profile(profile, period)

    def stable(hz: float) -> bool:
        return cell_loop(system, calibration_gains(gains, hz), op, cd=cd).stable()

    if not stable(0.0):
        raise CalibrationLoopError(
            f"the loop model predicts the friction calibration's loop on {system.name} unstable "
            "even without the disturbance observer (its position gains at this period)"
        )
    if stable(SEARCH_TOP_HZ):
        return SEARCH_TOP_HZ
    lo, hi = 0.0, SEARCH_TOP_HZ
    for _ in range(SEARCH_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return hi


def calibration_observer_hz(system, gains: Gains, profile, period: float) -> float:
    """Hz: the calibration's observer bandwidth (module docstring), to 0.01 Hz."""
    boundary = observer_boundary(system, gains, profile, period)
    return round(min(OBSERVER_MAX_HZ, boundary / OBSERVER_MARGIN), 2)


__all__ = [
    "CalibrationLoopError",
    "OBSERVER_MARGIN",
    "OBSERVER_MAX_HZ",
    "calibration_gains",
    "calibration_observer_hz",
    "observer_boundary",
]
