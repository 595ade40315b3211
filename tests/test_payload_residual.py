"""The payload identification's residual (control.payload_residual): its covariance against
the runtime's own identification on the simulated plant, and the wrench it puts on the
object."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from generator.description.system import load_system
from generator.simulation.control import payload_residual as pr
from generator.simulation.control.runtime_controller import RuntimeController
from generator.simulation.experiments.closed_loop import cell_for, prepare
from generator.simulation.experiments.scenarios import Scenario
from generator.simulation.plant.profile import PlantProfile

SEEDS = 12


def test_covariance_predicts_the_identifications_on_the_plant():
    """SEEDS identifications of the dual PUMA's rod by the C runtime, as a run prepares (tare,
    five poses of the plant's static equilibrium, the run's sensors and encoders, the seed's
    object mismatch; ``closed_loop.prepare``, which refuses a failed identification):
    their errors e against the predicted Σ_x. With e ~ N(0, Σ_x), eᵀ Σ_x⁻¹ e is χ² with 4
    degrees of freedom, mean 4 and variance 8, so its mean over SEEDS draws lies within 3 of
    its standard deviations √(8 / SEEDS) of 4 (a covariance off by 2× in every direction
    gives 2 or 8: outside). Left out by the model and in the runs: the encoders' quantum, the
    grasp's sag, the friction's hold."""
    system = load_system("dual_puma560_rod")
    cov = pr.residual_covariance(system, PlantProfile.realistic(0))
    inv = np.linalg.inv(cov)
    scenario = Scenario(system, "track")
    stats = []
    for seed in range(SEEDS):
        cell = cell_for(system, "track", profile=PlantProfile.realistic(seed))
        ctrl = RuntimeController(scenario, cell.gains, generated=cell.generated, dt=cell.dt_ctrl)
        ctrl.preparation = {}
        prepare(ctrl, cell, scenario, tare=True, identify=True, friction="described")
        est = ctrl.preparation["payload"]
        e = np.r_[
            est["mass"] - est["true_mass"],
            est["mass"] * np.asarray(est["com"]) - est["true_mass"] * est["true_com"],
        ]
        stats.append(e @ inv @ e)
    half = 3.0 * np.sqrt(8.0 / SEEDS)
    assert 4.0 - half < np.mean(stats) < 4.0 + half, stats


def test_no_sensor_noise_no_residual():
    system = load_system("dual_puma560_rod")
    assert not pr.residual_covariance(system, PlantProfile.ideal()).any()


def test_object_wrench_is_gravity_on_the_error():
    """W_g against the gravity wrench of a point mass δm at δc (R δc from O_a, world):
    force δm g, moment (R δc) × δm g; and its sources act at the object only."""
    R = pin.exp3(np.array([0.2, -0.1, 0.4]))
    dm, dc = 0.3, np.array([0.01, -0.02, 0.03])
    w = pr.object_wrench(np.r_[dm, dm * dc], R)
    g = np.array([0.0, 0.0, -9.81])
    np.testing.assert_allclose(w[:3], dm * g)
    np.testing.assert_allclose(w[3:], np.cross(R @ dc, dm * g), atol=1e-15)


def test_sensor_maps_move_a_wrench_to_the_object():
    """D_i of each hand against Pinocchio's action of the hand-to-object transform on a
    force (at O_hi, hand axes, to O_a, Σa axes)."""
    system = load_system("dual_puma560_rod")
    f = pin.Force(np.array([1.0, -2.0, 0.5]), np.array([0.1, 0.3, -0.2]))
    for m, D in zip(system.arms, pr.sensor_maps(system), strict=True):
        aXh = pin.SE3(m.grasp).inverse()  # Σa ← hand
        np.testing.assert_allclose(D @ f.vector, aXh.act(f).vector, atol=1e-14)


@pytest.mark.parametrize("name", ["dual_puma560_rod"])
def test_covariance_shrinks_with_samples(name):
    """Four times the samples per pose and at the tare: every variance a quarter."""
    system = load_system(name)
    p = PlantProfile.realistic(0)
    a = pr.residual_covariance(system, p)
    b = pr.residual_covariance(system, p, samples_per_pose=160, tare_samples=800)
    np.testing.assert_allclose(b, a / 4.0, rtol=1e-12, atol=1e-20)
