"""Plant realism (generator.simulation.profile, the compliant grasp of plant.Plant, the sampling
effects of experiments.run): each effect on its own, open loop (no C runtime).

Tolerances, each where used:
- at rest the compliant plant's wrist wrenches equal the rigid plant's to 1e-4 N / N m: they
  differ only by the springs' static sag m g/(r k_t) = 7.4 µm as a lever of the 7.4 N each
  hand carries (5e-5 N m);
- rigid limit: the object trajectory under a torque step (30 ms) differs from the rigid
  plant's by an amount ∝ 1/k (measured ratios ≈ 10 per decade); asserted: each decade of
  stiffness at least 3× closer, and < 2e-6 m at 100× the default;
- step: ROS2 at the default 0.1 ms against 0.025 ms, wrist wrenches within 5 % of their
  change (measured 3 % against 1/64 ms);
- energy (no friction, no gravity, no torque, default damping): never increases from step to
  step (L-stable, dissipative), and the energy lost over 30 ms agrees with a 4× smaller step
  to 1e-3 relative (measured 1e-4);
- the delay test compares the ideal (rigid) plant's runs at 1e-9 (they are the same
  computation shifted by one sample, up to the 1e-12 drift of the rigid constraints).
"""

import dataclasses

import numpy as np
import pytest

from generator.description.system import load_system
from generator.simulation import Scenario, SensorNoise, Track, run
from generator.simulation.plant import PLANT_FACTORIES
from generator.simulation.plant.pinocchio_plant import Plant
from generator.simulation.plant.profile import (
    COMPLIANT_DT_PLANT,
    Encoders,
    GraspCompliance,
    ModelMismatch,
    PlantProfile,
    joint_torque_limits,
    perturbed_system,
    profile_by_name,
)

SYSTEM = load_system("dual_puma560_rod")
START = Scenario(SYSTEM, "track").start_state()


def step_response(plant: Plant, h: float, T: float = 0.03, every: float = 1e-3):
    """Object position and wrist wrenches every ``every`` s under hold torque + a step (5 N m
    at arm 0's shoulder, 1 N m at arm 1's wrist roll) from rest."""
    q, v = plant.state(START.q, START.qd)
    tau = plant.hold_torque(START.q)
    tau[1] += 5.0
    tau[9] += 1.0
    n, m = int(round(T / h)), int(round(every / h))
    p, f = [], []
    for k in range(n + 1):
        if k % m == 0:
            p.append(plant.object_pose(q)[:3, 3])
            f.append(plant.measure(q, v, tau).f_h)
        if k < n:
            q, v = plant.step(q, v, tau, h)
    return np.array(p), np.array(f)


# --------------------------------------------------------------------------------------------
# Model mismatch and torque limits


def test_perturbed_system_scales_the_object_links_and_friction_seeded():
    mm = ModelMismatch()
    a, b = perturbed_system(SYSTEM, mm), perturbed_system(SYSTEM, mm)
    c = perturbed_system(SYSTEM, mm, seed=5)
    assert a.object.mass == pytest.approx(1.2 * SYSTEM.object.mass)
    np.testing.assert_allclose(a.object.inertia, 1.2 * SYSTEM.object.inertia)
    factors = []
    for m0, m1, m2, mc in zip(SYSTEM.arms, a.arms, b.arms, c.arms, strict=True):
        np.testing.assert_array_equal(m0.base, m1.base)
        for j0, j1, j2, jc in zip(
            m0.arm.joints, m1.arm.joints, m2.arm.joints, mc.arm.joints, strict=True
        ):
            assert j1.link.mass == j2.link.mass  # seeded
            if j0.link.mass > 0:
                s = j1.link.mass / j0.link.mass
                factors.append(s)
                assert 0.9 <= s <= 1.1
                np.testing.assert_allclose(j1.link.inertia, s * np.asarray(j0.link.inertia))
                assert jc.link.mass != j1.link.mass
            assert j1.viscous == pytest.approx(2 * j0.viscous)
            assert j1.coulomb == pytest.approx((2 * j0.coulomb[0], 2 * j0.coulomb[1]))
            assert j1.armature == j0.armature
            np.testing.assert_array_equal(j1.placement, j0.placement)
    assert np.std(factors) > 0.01  # independent per link
    assert perturbed_system(SYSTEM, None) is SYSTEM
    assert SYSTEM.object.mass == 1.5  # the description itself is untouched


def test_torque_limits_from_effort_or_override_and_clipped_by_the_plant():
    lim = joint_torque_limits(SYSTEM, "effort")
    effort = [getattr(j, "effort", np.inf) for m in SYSTEM.arms for j in m.arm.joints]
    np.testing.assert_array_equal(lim, np.asarray(effort, dtype=float))
    puma = (97.6, 186.4, 89.4, 24.2, 20.1, 21.3)
    np.testing.assert_array_equal(joint_torque_limits(SYSTEM, puma), np.tile(puma, 2))
    assert joint_torque_limits(SYSTEM, None) is None
    with pytest.raises(ValueError):
        joint_torque_limits(SYSTEM, (1.0, 2.0))
    plant = Plant(SYSTEM, torque_limit=np.tile(puma, 2))
    tau = np.tile([200.0, -300.0, 10.0, -30.0, 5.0, 25.0], 2)
    np.testing.assert_array_equal(
        plant.applied_torque(tau), np.tile([97.6, -186.4, 10.0, -24.2, 5.0, 21.3], 2)
    )
    q, v = plant.state(START.q, START.qd)
    free = Plant(SYSTEM)
    np.testing.assert_allclose(
        plant.acceleration(q, v, tau), free.acceleration(q, v, plant.applied_torque(tau)), atol=1e-9
    )


# --------------------------------------------------------------------------------------------
# Compliant grasp


def test_compliant_grasp_at_rest_reads_the_rigid_wrist_wrenches_and_stays_at_rest():
    rigid, soft = Plant(SYSTEM), Plant(SYSTEM, grasp=GraspCompliance())
    c_t, c_r = GraspCompliance().damping(SYSTEM.object)
    assert c_t == pytest.approx(0.2 * np.sqrt(1e6 * 1.5))
    assert c_r == pytest.approx(0.2 * np.sqrt(1e4 * np.trace(SYSTEM.object.inertia) / 3))
    f = []
    for p in (rigid, soft):
        q, v = p.state(START.q, START.qd)
        m = p.measure(q, v, p.hold_torque(START.q))
        f.append(m.f_h)
        assert np.abs(m.acceleration).max() < 1e-6  # static equilibrium
        assert np.abs(m.f_r).max() < 1e-4
    np.testing.assert_allclose(f[1], f[0], atol=1e-4)
    assert np.abs(f[0]).max() > 7.0  # each hand carries half the 1.5 kg rod
    # the sag: m g / (r k_t) below where the hands put the rod
    assert soft.last_drift()[0] == pytest.approx(1.5 * 9.81 / 2e6, rel=1e-6)


def test_compliant_grasp_converges_to_the_rigid_plant_as_it_stiffens():
    p_rigid, _ = step_response(Plant(SYSTEM), 1e-3)
    errors = []
    for scale in (0.1, 1.0, 10.0, 100.0):
        g = GraspCompliance(k_t=1e6 * scale, k_r=1e4 * scale)
        h = COMPLIANT_DT_PLANT / np.sqrt(scale) if scale > 1 else COMPLIANT_DT_PLANT
        h = 1e-3 / int(np.ceil(1e-3 / h))
        p, _ = step_response(Plant(SYSTEM, grasp=g), h)
        errors.append(np.abs(p - p_rigid).max())
    assert np.ptp(p_rigid[:, 0]) + np.ptp(p_rigid[:, 2]) > 1e-5  # it does move
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert fine < coarse / 3.0, errors
    assert errors[-1] < 2e-6, errors


def test_compliant_step_size_and_energy():
    ref_p, ref_f = step_response(Plant(SYSTEM, grasp=GraspCompliance()), COMPLIANT_DT_PLANT / 4)
    p, f = step_response(Plant(SYSTEM, grasp=GraspCompliance()), COMPLIANT_DT_PLANT)
    change = np.abs(ref_f - ref_f[0]).max()
    assert change > 0.5
    assert np.abs(f - ref_f).max() < 0.05 * change
    assert np.abs(p - ref_p).max() < 1e-6
    # energy with the default damping, no friction / gravity / torque: dissipated, never gained
    lost = []
    for h in (COMPLIANT_DT_PLANT, COMPLIANT_DT_PLANT / 4):
        plant = Plant(SYSTEM, grasp=GraspCompliance(), friction=False, gravity=False)
        q, v = plant.state(START.q, START.qd)
        v = v.copy()
        v[: SYSTEM.n] = 0.3 * np.random.default_rng(0).standard_normal(SYSTEM.n)
        e = [sum(plant.energy(q, v))]
        for _ in range(int(round(0.03 / h))):
            q, v = plant.step(q, v, np.zeros(SYSTEM.n), h)
            e.append(sum(plant.energy(q, v)))
        e = np.array(e)
        assert np.all(np.diff(e) <= 1e-12 * e[0])
        lost.append(1.0 - e[-1] / e[0])
    assert lost[0] > 0.05  # the grasp's damping acts
    assert abs(lost[0] - lost[1]) < 1e-3 * lost[1]


# --------------------------------------------------------------------------------------------
# Sampling effects


def _stepper(t_step: float):
    """An open-loop 'controller': hold torque, plus 3 N m at arm 0's shoulder from t_step."""
    hold = Plant(SYSTEM).hold_torque(START.q)

    def ctrl(t, theta, dtheta, f_h):
        tau = hold.copy()
        if t >= t_step - 1e-12:
            tau[1] += 3.0
        return tau

    return ctrl


def test_delay_shifts_the_response_by_one_sample():
    res = {
        d: run(SYSTEM, "track", _stepper(0.021), duration=0.1, profile=PlantProfile.ideal(delay=d))
        for d in (0, 1)
    }
    a, b = res[0], res[1]
    np.testing.assert_array_equal(a["tau"], b["tau"])  # the same commands...
    np.testing.assert_array_equal(b["tau_applied"][1:], a["tau_applied"][:-1])  # ...applied later
    np.testing.assert_array_equal(b["tau_applied"][0], a["tau_applied"][0])  # the hold torque
    for key in ("p_a", "theta", "f_h_true"):
        np.testing.assert_allclose(b[key][1:], a[key][:-1], atol=1e-9, rtol=0)
    assert np.abs(a["p_a"][-1] - a["p_a"][0]).max() > 1e-4  # the step did move the rod
    assert int(b["delay"]) == 1


def test_force_sensor_bias_noise_and_unloaded_samples_for_a_tare():
    spec = SensorNoise(force_std=0.5, moment_std=0.05, bias_force=1.0, bias_moment=0.1, seed=3)
    s = spec.sensors(2)
    for i in range(2):
        assert np.linalg.norm(s.bias[6 * i : 6 * i + 3]) == pytest.approx(1.0)
        assert np.linalg.norm(s.bias[6 * i + 3 : 6 * i + 6]) == pytest.approx(0.1)
    assert not np.allclose(s.bias[:3], s.bias[6:9])  # independent directions per hand
    np.testing.assert_array_equal(spec.sensors(2).bias, s.bias)  # seeded
    unloaded = s.samples_unloaded(2000)
    np.testing.assert_allclose(unloaded.mean(axis=0), s.bias, atol=4 * 0.5 / np.sqrt(2000))
    np.testing.assert_allclose(unloaded.std(axis=0), np.tile([0.5] * 3 + [0.05] * 3, 2), rtol=0.08)
    # in a run: the raw reading carries the bias; the hook sees the run's own sensors
    seen = {}

    def hook(sensors, f_true):
        seen["bias"], seen["f_true"] = sensors.bias.copy(), f_true
        seen["tare"] = sensors.samples_unloaded(200).mean(axis=0)

    res = run(
        SYSTEM,
        "track",
        _stepper(1.0),
        duration=0.35,
        profile=PlantProfile.ideal(sensors=spec),
        sensor_hook=hook,
    )
    err = res["f_h"] - res["f_h_true"]
    np.testing.assert_array_equal(seen["bias"], s.bias)
    np.testing.assert_allclose(err.mean(axis=0), s.bias, atol=4 * 0.5 / np.sqrt(50))
    np.testing.assert_allclose(seen["f_true"], res["f_h_true"][0], atol=1e-9)
    tared = res["f_h"] - seen["tare"]  # what a tare against the unloaded samples leaves
    assert np.abs((tared - res["f_h_true"]).mean(axis=0)).max() < 4 * 0.5 * (
        1 / np.sqrt(50) + 1 / np.sqrt(200)
    )


def test_encoder_quantisation_and_estimated_velocity():
    q = 1e-4
    res = run(
        SYSTEM,
        Track(),
        _stepper(0.014),
        duration=0.2,
        profile=PlantProfile.ideal(encoders=Encoders(resolution=q)),
    )
    th, th_m, dth_m = res["theta"], res["theta_meas"], res["dtheta_meas"]
    np.testing.assert_allclose(th_m / q, np.round(th_m / q), atol=1e-6)  # on the grid
    assert np.abs(th_m - th).max() <= q / 2 + 1e-12
    assert np.abs(th_m - th).max() > q / 4  # the step is visible
    np.testing.assert_allclose(dth_m[1:], np.diff(th_m, axis=0) / 0.007, atol=1e-9)
    np.testing.assert_allclose(dth_m[0], 0.0, atol=1e-12)  # at rest: θ_{-1} = θ_0
    assert np.abs(dth_m - res["dtheta"]).max() > 1e-3  # not the plant's velocity
    # a low-pass of τ = T: y_k = y_{k-1} + ½ (x_k − y_{k-1})
    r = Encoders(resolution=q, filter_time=0.007).reader(0.007)
    x = [r.read(t, np.zeros(SYSTEM.n))[1] for t in th]
    raw = np.vstack([np.zeros(SYSTEM.n), np.diff(th_m, axis=0) / 0.007])
    y = np.zeros(SYSTEM.n)
    for k in range(len(th)):
        y = y + 0.5 * (raw[k] - y)
        np.testing.assert_allclose(x[k], y, atol=1e-9)
    # the controller got the measured values
    calls = []
    run(
        SYSTEM,
        "track",
        lambda t, a, b, f: calls.append((a, b)) or _stepper(1)(t, a, b, f),
        duration=0.021,
        profile=PlantProfile.ideal(encoders=Encoders()),
    )
    assert np.allclose(calls[1][0] / q, np.round(calls[1][0] / q))


# --------------------------------------------------------------------------------------------
# Profiles


def test_profiles_defaults_and_ideal_is_todays_loop():
    ideal, real = profile_by_name("ideal"), profile_by_name("realistic")
    assert ideal.grasp is None and ideal.mismatch is None and ideal.delay == 0
    assert ideal.sensors is None and ideal.encoders is None and ideal.torque_limit is None
    assert ideal.plant_dt() == 1e-3 and ideal.plant_system(SYSTEM) is SYSTEM
    assert real.grasp == GraspCompliance(1e6, 1e4, 0.1) and real.delay == 1
    assert real.torque_limit == "effort" and real.mismatch == ModelMismatch(0.2, 0.1, 2.0, 0)
    assert (real.sensors.force_std, real.sensors.moment_std) == (0.5, 0.05)
    assert (real.sensors.bias_force, real.sensors.bias_moment) == (1.0, 0.1)
    assert real.encoders == Encoders(1e-4, "difference", 0.005)
    assert real.plant_dt() == COMPLIANT_DT_PLANT == 1e-4
    assert dataclasses.replace(real, grasp=None).plant_dt() == 1e-3
    assert "pinocchio" in PLANT_FACTORIES
    # ideal profile == the loop without a profile, to the bit
    a = run(SYSTEM, "track", _stepper(0.014), duration=0.05)
    b = run(SYSTEM, "track", _stepper(0.014), duration=0.05, profile=PlantProfile.ideal())
    for key in ("p_a", "theta", "f_h", "tau_applied"):
        np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_array_equal(a["theta_meas"], a["theta"])
    with pytest.raises(ValueError, match="unknown plant"):
        run(SYSTEM, "track", _stepper(1), duration=0.007, plant="nope")


def test_realistic_profile_open_loop_run_and_cli(tmp_path, capsys):
    """A few samples of the realistic profile in the loop; the CLI's profile options."""
    res = run(SYSTEM, "press", _stepper(1.0), duration=0.035, profile=PlantProfile.realistic())
    assert float(res["dt_plant"]) == 1e-4 and int(res["delay"]) == 1
    assert np.all(np.isfinite(res["p_a"]))
    assert np.abs(res["f_h"] - res["f_h_true"]).max() > 0.3  # noise and bias
    assert float(res["max_drift_position"]) < 1e-4  # grasp deflection, µm scale
    import argparse
    import json

    from generator.simulation.experiments.cli import add_simulate_parser

    parser = argparse.ArgumentParser(prog="multiarm")
    add_simulate_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(
        [
            "simulate",
            "press",
            "--duration",
            "0.021",
            "--out",
            str(tmp_path),
            "--json",
            "-q",
            "--delay",
            "2",
            "--grasp-stiffness",
            "2e6",
            "2e4",
        ]
    )
    assert args.plant_profile == "realistic" and args.plant == "pinocchio"
    args.func(args)
    report = json.loads(capsys.readouterr().out)
    prof = report["plant_profile"]
    assert prof["name"] == "realistic" and prof["delay"] == 2
    assert prof["grasp"]["k_t"] == 2e6 and prof["grasp"]["k_r"] == 2e4
    assert prof["dt_plant"] == 1e-4
