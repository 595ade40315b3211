"""Short closed-loop runs of the shipped law on the realistic profile, on both plants (issue 12).

Each run is the start of an experiment (track: rest then the first straight line; press: the
ramp to 20 N and the start of the hold) with every realistic effect on (compliant grasp, one
sample of delay, noisy biased sensors after the tare, quantised encoders, torque limits, model
mismatch with the 20 % heavier rod) and the payload identified first. What is checked is what
must hold in any run: no runtime fault, no saturation, no lost contact, and errors bounded
well inside what a diverging run shows within the same time (the unstable ideal-plant gains
reach tens of millimetres and hundreds of newtons:
``test_ideal_gains_diverge_on_the_realistic_cell``).
The full-length figures against the issue's targets are ``multiarm simulate`` (results/).
"""

from __future__ import annotations

import pytest

from generator.description.system import load_system
from generator.simulation.control.gains import IDEAL_GAINS
from generator.simulation.experiments import closed_loop as cl
from generator.simulation.experiments import metrics as mt
from generator.simulation.experiments.scenarios import Scenario
from generator.simulation.plant.profile import PlantProfile

SYSTEM = load_system("dual_puma560_rod")
DURATION = {"track": 1.5, "press": 1.2}


def _run(experiment, plant, gains=None, identify=True):
    scenario = Scenario(SYSTEM, experiment)
    res, ctrl = cl.simulate(
        SYSTEM,
        scenario,
        gains,
        duration=DURATION[experiment],
        profile=PlantProfile.realistic(),
        plant=plant,
        identify=identify,
    )
    return mt.compute(res, scenario), res, ctrl


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_track_start_is_stable(plant):
    m, res, ctrl = _run("track", plant)
    assert int(res["faults"]) == 0 and m["saturated_steps"] == 0
    # bounds: 3x the full-length figures of results/ (0.5-0.6 mm, 4-6 N) on either plant
    assert m["position_rms_mm"] < 2.0, m
    assert m["internal_force_rms_N"] < 20.0, m
    est = ctrl.preparation["payload"]
    assert abs(est["mass"] - est["true_mass"]) < 0.05 * est["true_mass"], est


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_press_start_is_stable(plant):
    m, res, _ = _run("press", plant)
    assert int(res["faults"]) == 0 and m["saturated_steps"] == 0
    assert m["contact_lost_samples"] == 0, m
    assert m["contact_error_max_N"] < 15.0, m


def test_ideal_gains_diverge_on_the_realistic_cell():
    """The reference of the bounds above: the gains tuned on the ideal plant, same run."""
    m, res, _ = _run("press", "pinocchio", gains=IDEAL_GAINS["press"], identify=False)
    assert m["internal_force_rms_N"] > 100.0 or int(res["faults"]) > 0, m
