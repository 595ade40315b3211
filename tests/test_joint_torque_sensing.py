"""Link-side joint torque sensing: both plants' τ_s against an independent computation of the
link side, the sensors' errors, the joint torque loop's gain bound (the sampled loop alone, by
its matrix and by a finely integrated joint), the adapter's parameters, and a short closed-loop
run where the sensing beats none (multiarm_runtime.h "Joint torque sensing";
runtime_c/tests/test_jts.c holds the C side)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from generator.description.system import load_system
from generator.simulation.control import jts_loop
from generator.simulation.plant import PLANT_FACTORIES
from generator.simulation.plant.profile import PlantProfile
from generator.simulation.plant.sensors import TorqueSensorNoise


def _states(system, plant, count=3, seed=4):
    """(q, v, τ) at a few states about home: joint speeds both ways and one joint at rest
    (MuJoCo's dry friction then sticks), torques about the hold."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        dtheta = 0.3 * rng.standard_normal(system.n)
        dtheta[0] = 0.0
        q, v = plant.state(np.asarray(system.home, dtype=float), dtheta)
        tau = plant.hold_torque(np.asarray(system.home)) + 3.0 * rng.standard_normal(system.n)
        yield q, v, tau


@pytest.mark.parametrize("profile", [PlantProfile.ideal(), PlantProfile.realistic()])
def test_pinocchio_tau_s_is_the_link_side_inverse_dynamics(profile):
    """τ_s = RNEA of the links alone (armature zero) at the solve's (θ, θ̇, θ̈) plus J_iᵀ of the
    hand's wrench on the object: the drive's torque less friction and the rotor's share."""
    import pinocchio as pin

    system = load_system("dual_puma560_rod")
    plant = PLANT_FACTORIES["pinocchio"](profile.plant_system(system), profile=profile)
    links = pin.Model(plant.model)
    links.armature[:] = 0.0
    data = links.createData()
    assert np.max(plant.model.armature[: system.n]) > 0.1  # the rotors are there to take out
    for q, v, tau in _states(system, plant):
        m = plant.measure(q, v, tau)
        theta = q[: system.n]
        ref = pin.rnea(links, data, q, v, m.acceleration)[: system.n].copy()
        for i, sl in enumerate(system.slices):
            ref[sl] += plant.chain.hand_jacobian(theta, i).T @ m.f_h_world[i]
        scale = max(1.0, float(np.max(np.abs(ref))))
        assert np.max(np.abs(m.joint_torque - ref)) <= 1e-9 * scale
        # and it is not the command: the friction and the rotors' share are out of it
        assert np.max(np.abs(m.joint_torque - plant.applied_torque(tau))) > 1e-3


@pytest.mark.parametrize("profile", [PlantProfile.ideal(), PlantProfile.realistic()])
def test_mujoco_tau_s_is_the_link_side_inverse_dynamics(profile):
    """τ_s (drive + qfrc_passive + the friction-dof efc rows − armature·qacc) = mj_rne (no
    armature) at qacc less the welds' constraint force on the arms' dofs, at moving and
    sticking joints."""
    import mujoco

    system = load_system("dual_puma560_rod")
    plant = PLANT_FACTORIES["mujoco"](profile.plant_system(system), profile=profile)
    n = system.n
    for q, v, tau in _states(system, plant):
        m = plant.measure(q, v, tau)
        d = plant.data
        rne = np.zeros(plant.nv)
        mujoco.mj_rne(plant.model, d, 1, rne)
        friction = np.zeros(plant.nv)
        rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
        assert rows.size == n  # a dry-friction row per arm joint
        np.add.at(friction, d.efc_id[rows], d.efc_force[rows])
        ref = rne[:n] - (d.qfrc_constraint - friction)[:n]
        scale = max(1.0, float(np.max(np.abs(ref))))
        assert np.max(np.abs(m.joint_torque - ref)) <= 1e-8 * scale


def test_sensors_add_seeded_noise_and_quantise():
    spec = TorqueSensorNoise.realistic(seed=3)
    assert (spec.std, spec.resolution) == (0.05, 0.01)
    a, b = spec.sensors(12), spec.sensors(12)
    true = np.linspace(-20.0, 20.0, 12)
    reads = np.array([a.read(true) for _ in range(4000)])
    np.testing.assert_array_equal(reads[0], b.read(true))  # seeded
    steps = reads / spec.resolution
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)  # on the resolution's grid
    err = reads - true
    assert abs(err.mean()) < 5e-3 and 0.045 < err.std() < 0.055
    exact = TorqueSensorNoise().sensors(12)
    np.testing.assert_array_equal(exact.read(true), true)


def test_gain_bound_of_the_loop_alone_is_one():
    """On a grid of slow and stiff joints, filters, delays and rotor shares the loop alone is
    stable for every K_T below 1 and unstable above (a real pole through z = 1)."""
    assert jts_loop.gain_bound(step=0.01) == pytest.approx(0.99)
    assert jts_loop.GAIN_MAX == 1.0
    from generator.codegen.runtime_binding import JTS_GAIN_MAX

    assert JTS_GAIN_MAX == jts_loop.GAIN_MAX
    for stiff in (1e-2, 1.0, 3.0):
        for d in (0, 1, 2):
            assert jts_loop.spectral_radius(0.99, 0.3, stiff, 0.9, d) < 1.0
            assert jts_loop.spectral_radius(1.01, 0.3, stiff, 0.9, d) > 1.0
    # a model without rotors (Â = 0) cancels the rotor's reaction too: the same bound
    assert jts_loop.spectral_radius(0.99, 0.3, 1.0, 0.9, 1, rho_model=0.0) < 1.0


def _integrate(k_t: float, *, J=3.0, A=2.0, b=300.0, T=1e-3, beta=0.12, d=1, steps=3000):
    """The loop by fine integration (independent of ``loop_matrix``): a joint J θ̈ = u − b θ̇
    under the held command, a sensor reading u − b θ̇ − A θ̈ at each sample, the runtime's
    estimator (the differenced speed's rotor share, the filter, the delay). Returns |θ̇| at
    the end over its start."""
    sub = 200
    h = T / sub
    w, f = 0.1, 0.0
    queue = [0.0] * (d + 1)  # commands in flight; queue[0] is held now
    w_prev = w
    for _ in range(steps):
        u = queue[0]
        for _ in range(sub):
            w += h * (u - b * w) / J  # explicit Euler, h b / J = 5e-4
        acc_end = (u - b * w) / J
        tau_s = u - b * w - A * acc_end
        a = (w - w_prev) / T
        f += beta * (u - tau_s - A * a - f)
        queue = queue[1:] + [k_t * f]
        w_prev = w
    return abs(w) / 0.1


def test_the_bound_by_fine_integration():
    assert _integrate(0.95) < 1.0  # the loss cancelled to 95 %: the joint still settles
    assert _integrate(1.05) > 10.0  # 5 % more than it loses: it runs away
    assert math.isfinite(_integrate(1.0))


def test_the_adapter_sets_the_loop_from_the_description():
    """RuntimeController(joint_torque=True): K_T, the cutoff and the description's rotor
    inertias (the generated model has its rotors) in the committed parameters."""
    from generator.simulation.control import runtime_controller as rc
    from generator.simulation.experiments.scenarios import Scenario

    system = load_system("dual_puma560_rod")
    ctrl = rc.RuntimeController(Scenario(system, "track"), joint_torque=True, log=False)
    c = ctrl.ctrl
    assert ctrl.reads_joint_torque
    assert (c.jts_gain, c.jts_cutoff) == (rc.JTS_GAIN, rc.JTS_CUTOFF_HZ)
    armature = [j.armature for mount in system.arms for j in mount.arm.joints]
    np.testing.assert_allclose(c.jts_armature, armature)
    assert not c.pending()
    off = rc.RuntimeController(Scenario(system, "track"), log=False)
    assert off.ctrl.jts_gain == 0.0 and not off.reads_joint_torque


SENSING_FACTOR = 1.7
"""Sensing on cuts the short track's internal force RMS by at least this on the Pinocchio
plant with the plant's friction twice what the controller knows (measured at K_T 0.5, 20 Hz:
3.04 → 1.55 N, 1.97 ×; position 0.99 → 0.49 mm)."""


def test_sensing_beats_none_on_the_unknown_friction():
    """The dual PUMA, modern hardware, the description's friction (half the plant's) and no
    identification: the joint torque loop takes the friction the controller does not know out
    of the loop, ``SENSING_FACTOR`` less internal force and less position error."""
    from generator.simulation.control.gain_rule import derive
    from generator.simulation.experiments import metrics as mt
    from generator.simulation.experiments.closed_loop import cell_for, simulate_cell
    from generator.simulation.experiments.scenarios import Scenario, experiment_by_name, reachable
    from generator.simulation.plant.hardware import hardware_by_name

    system = load_system("dual_puma560_rod")
    config, _ = reachable(system, experiment_by_name("track").compressed())
    scenario = Scenario(system, config)
    out = {}
    for sensing in (False, True):
        hw = hardware_by_name("modern", joint_torque_sensing=sensing)
        profile = hw.applied(PlantProfile.realistic())
        rule = derive(system, "track", profile, period=hw.period)
        cell = cell_for(system, "track", profile=profile, gains=rule.gains, dt_ctrl=hw.period)
        with np.errstate(all="ignore"):
            res, _ = simulate_cell(cell, scenario, friction="described")
        out[sensing] = mt.compute(res, scenario)
        assert out[sensing]["faults"] == 0
    off, on = out[False], out[True]
    assert on["internal_force_rms_N"] * SENSING_FACTOR <= off["internal_force_rms_N"], (off, on)
    assert on["position_rms_mm"] < off["position_rms_mm"]


def test_design_space_takes_a_sensing_axis():
    """The sweep's sensing axis: off by default (the committed table's points and file names),
    on when asked, with its own files and a table column."""
    from generator.simulation.experiments import design_space as ds

    off = ds.points(("pinocchio",))
    assert {p["sensing"] for p in off} == {False}
    both = ds.points(("pinocchio",), ds.SENSING)
    assert len(both) == 2 * len(off)
    names = {ds.point_name(p) for p in both}
    assert len(names) == len(both)
    assert ds.point_name(off[0]) == "track_pinocchio_described_1e-04_7ms.json"
    on = dict(off[0], sensing=True)
    assert ds.point_name(on).endswith("_7ms_jts.json")

    def run(point, force):
        return dict(point, metrics={"internal_force_rms_N": force})

    plain = ds.markdown([run(off[0], 1.5)])
    assert "sensing" not in plain.split("\n")[4] and "| 1.50 |" in plain
    mixed = ds.markdown([run(off[0], 1.5), run(on, 0.5)])
    assert "joint torque sensing" in mixed
    assert "| pinocchio | on | described | 0.0001 | 7 |" in mixed and "| 0.50 |" in mixed
    # the axes' options choose points; the table has a row per point run, none for the others
    sub = ds.points(("pinocchio",), (True,), ("identified",), (1e-5,), (0.001,))
    assert [(p["experiment"], p["sensing"], p["period"]) for p in sub] == [
        ("track", True, 0.001),
        ("press", True, 0.001),
    ]
    rows = [x for x in ds.markdown([run(sub[0], 0.4)]).splitlines() if x.startswith("| pinocchio")]
    assert rows == ["| pinocchio | on | identified | 1e-05 | 1 | nan | 0.40 | nan | nan |"]
