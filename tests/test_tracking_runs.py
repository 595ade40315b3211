"""The loop model's predicted RMS (with its tracking term) against a closed-loop run.

A system nobody tuned the law for (two UR10s holding a box, from example-robot-data's URDFs),
the short track (every segment of the 10 s track in 4 s: the line, the circle and the turn
faster, so the tracking term is most of the pose error), the realistic profile at one seed,
the gain rule's gains, the Pinocchio plant. The prediction (``cell_margins.noise_rms`` along the
run's own reference path) is computed before the run. Why the bands: the model is the cell
linearised at home, the run the nonlinear cell with one draw of the mismatch and the noise.
Over five seeds of the full track (docs/loop_model.md) the predicted position was 0.79-0.86 ×
the simulated, and the internal wrench of this law's resonant 7 ms loop (26° of phase margin)
1.2-1.6 × (0.192 N m predicted, 0.117-0.141 simulated): the position is held within 1.6× either
way, the wrench within [1/2, 1.6]. A model without the tracking term predicts a tenth of the
position error and fails (the last assertion). Measured here: 1.09, 0.76 and 0.63."""

from __future__ import annotations

import dataclasses

import pytest

from generator.description.system import load_system
from generator.simulation.control import cell_margins as cmg
from generator.simulation.control.cell_model import cell_loop
from generator.simulation.control.gain_rule import derive
from generator.simulation.control.loop_model import Operating, cell_directions
from generator.simulation.experiments import metrics as mt
from generator.simulation.experiments.closed_loop import simulate
from generator.simulation.experiments.scenarios import Scenario, experiment_by_name
from generator.simulation.plant.hardware import velocity_lag
from generator.simulation.plant.profile import PlantProfile

from helpers import ROOT

BANDS = {"position": (1 / 1.6, 1.6), "internal force": (0.5, 1.6), "internal moment": (0.5, 1.6)}
"""Simulated / predicted, per quantity (module docstring)."""


PROFILE = PlantProfile.realistic(seed=2)


@pytest.fixture(scope="module")
def cell():
    system = load_system(ROOT / "examples" / "systems" / "ur10_pair_box.closed.toml")
    scenario = Scenario(system, experiment_by_name("track").compressed())
    return system, scenario, derive(system, "track", PROFILE).gains


def _predicted_and_run(system, scenario, gains):
    """(predicted along the run's path, held at home, the run's metrics)."""
    cd = cell_directions(system)
    loop = cell_loop(system, gains, Operating.of_profile(PROFILE), cd=cd)
    path = scenario.reference_path(200)
    moving = cmg.Disturbances.of_profile(PROFILE, system, cd.cell, path=path, X=cd.X)
    predicted = cmg.noise_rms(loop, moving)
    held = cmg.noise_rms(loop, cmg.Disturbances.of_profile(PROFILE, system, cd.cell))
    res, _ = simulate(system, scenario, gains=gains, profile=PROFILE)
    return predicted, held, mt.compute(res, scenario)


@pytest.fixture(scope="module")
def rule_run(cell):
    return _predicted_and_run(*cell)


def test_predicted_rms_follows_a_run_of_a_system_nobody_tuned(rule_run):
    predicted, held, m = rule_run
    ratios = {
        "position": m["position_rms_mm"] * 1e-3 / predicted.position,
        "internal force": m["internal_force_rms_N"] / predicted.force,
        "internal moment": m["internal_moment_rms_Nm"] / predicted.moment,
    }
    for name, q in ratios.items():
        lo, hi = BANDS[name]
        assert lo <= q <= hi, (name, q, m, predicted)
    assert m["position_rms_mm"] * 1e-3 / held.position > 3.0 * BANDS["position"][1]


def test_the_velocity_lag_compensation_predicted_and_run(cell, rule_run):
    """The same cell with e_u against the reference delayed as the encoders' velocity is
    (``Gains.velocity_lag`` = T/2 + the 5 ms low-pass, the runtime's ``u_lag``): the run's
    position error falls by more than a third, and the model, told of the lag, still predicts
    it within the position band. Measured here: 0.200 -> 0.082 mm run, 0.183 -> 0.094 mm
    predicted (ratio 0.87); the full 10 s track, seed 0: 0.225 -> 0.076 mm. Without the lag
    reaching the runtime the run would not move; without it in the model the prediction would
    stay at the lagged loop's 0.183 mm, 2.2 x the run, and leave the band."""
    system, scenario, gains = cell
    lag = velocity_lag(PROFILE, 0.007)
    assert lag == 0.5 * 0.007 + PROFILE.encoders.filter_time
    predicted, _, m = _predicted_and_run(
        system, scenario, dataclasses.replace(gains, velocity_lag=lag)
    )
    assert m["position_rms_mm"] < (1 - 1 / 3) * rule_run[2]["position_rms_mm"], (m, rule_run[2])
    q = m["position_rms_mm"] * 1e-3 / predicted.position
    lo, hi = BANDS["position"]
    assert lo <= q <= hi, (q, m, predicted)
