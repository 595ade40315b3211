"""The friction calibration's observer bandwidth from the loop model
(``control.calibration_loop``), against the simulated calibration of a system nobody tuned it
for: the UR5 pair from example-robot-data's URDFs, whose calibration faulted the runtime at the
fixed 8.9 Hz the calibration used before.

The loop model predicts the calibration's boundary (the observer bandwidth at which the
calibration's loop turns unstable) before anything is simulated; the realistic cell (Pinocchio
plant, seed 0) then runs the calibration at the bandwidth chosen from it (half the boundary)
without a fault, and faults at 1.6 times the predicted boundary, where the model says the loop
is unstable (spectral radius above 1). Measured (seed 0): the calibration runs clean at 5.3, 6
and 7 Hz and faults at 8 Hz (81 steps) and 8.9 Hz (108) on Pinocchio; MuJoCo runs clean up to
8 Hz. The predicted boundary, 5.6 Hz, is 1.4-2.4 Hz early (about 25 %: the linearised loop at
one operating point leaves out how the moving arms' inertia changes): the prediction errs on
the safe side, by less than the factor 2 the choice keeps."""

from __future__ import annotations

import numpy as np
import pytest

from generator.description.system import load_system
from generator.simulation.control import calibration_loop as cl
from generator.simulation.control.cell_model import cell_loop
from generator.simulation.control.loop_model import Operating, cell_directions
from generator.simulation.experiments import calibration
from generator.simulation.experiments.closed_loop import cell_for
from generator.simulation.experiments.scenarios import Scenario, experiment_by_name
from generator.simulation.plant.profile import PlantProfile

from helpers import ROOT, prepared_for_calibration

PAST = 1.6
"""The multiple of the predicted boundary run to see the fault (9 Hz): past the simulated
boundary, so the test fails if the calibration stops faulting where the loop model says it
must (a loop model whose boundary moved late, or a calibration that no longer uses it)."""


@pytest.fixture(scope="module")
def ur5_cell():
    system = load_system(ROOT / "examples" / "systems" / "ur5_pair_box.closed.toml")
    profile = PlantProfile.realistic()
    cell = cell_for(system, "track", profile=profile, plant="pinocchio")
    boundary = cl.observer_boundary(system, cell.gains, profile, cell.dt_ctrl)
    return system, cell, boundary


def _calibrate(system, cell, hz: float, monkeypatch) -> dict:
    scenario = Scenario(system, experiment_by_name("track"))
    ctrl = prepared_for_calibration(cell, scenario)
    monkeypatch.setattr(calibration, "calibration_observer_hz", lambda *a: hz)
    return calibration.identify_friction(ctrl, cell, scenario)


def test_chosen_bandwidth_is_half_the_predicted_boundary(ur5_cell):
    system, cell, boundary = ur5_cell
    hz = cl.calibration_observer_hz(system, cell.gains, cell.profile, cell.dt_ctrl)
    assert 0.0 < boundary < cl.SEARCH_TOP_HZ
    assert hz == pytest.approx(min(cl.OBSERVER_MAX_HZ, boundary / cl.OBSERVER_MARGIN), abs=0.01)
    # the model's two sides of its boundary, one bisection step apart
    op, cd = Operating.of_profile(cell.profile, cell.dt_ctrl), cell_directions(system)
    step = cl.SEARCH_TOP_HZ / 2**cl.SEARCH_STEPS
    radius = [
        cell_loop(system, cl.calibration_gains(cell.gains, f), op, cd=cd).radius()
        for f in (boundary - step, boundary)
    ]
    assert radius[0] < 1.0 <= radius[1], radius


def test_calibration_runs_clean_at_the_chosen_bandwidth(ur5_cell, monkeypatch):
    system, cell, boundary = ur5_cell
    hz = cl.calibration_observer_hz(system, cell.gains, cell.profile, cell.dt_ctrl)
    est = _calibrate(system, cell, hz, monkeypatch)
    assert est["faulted_steps"] == 0 and est["refused"] is None, est["refused"]
    assert np.all(np.isfinite(est["viscous"])) and np.all(np.isfinite(est["coulomb_pos"]))
    # the UR5 pair's joints are friction-free (plant and description): no fit may show the
    # prior wrong (the runtime's estimate.kept), so the controller keeps 0
    assert not np.any(est["true_viscous"]) and not np.any(est["true_coulomb_pos"])
    assert est["kept_prior_not_significant"] == list(range(system.n)), est[
        "kept_prior_not_significant"
    ]


def test_calibration_faults_past_the_predicted_boundary(ur5_cell, monkeypatch):
    system, cell, boundary = ur5_cell
    est = _calibrate(system, cell, PAST * boundary, monkeypatch)
    assert est["faulted_steps"] > 0 and "faulted" in est["refused"], est["refused"]
