"""The simulation plant (generator.simulation): closed-chain integration, sensors, environments
and the experiments' references.

The controller here is a stand-in used only by these tests: joint-space PD towards the inverse
kinematics of the reference plus the plant's static closed-chain compensation
(``Plant.hold_torque``: gravity of the arms and each hand carrying 1/r of the object's weight).
It is not the paper's law (the C runtime is), just enough to move the plant along a path.

Tolerances (each stated where used):
- constraint drift with Baumgarte over 2 s of motion < 1e-6 m / 1e-6 rad (measured ~1e-10 with
  RK4 at 1 ms; symplectic Euler gives ~5e-6 m on the same path, which is why RK4 is the default);
- energy with zero torque, no friction, no gravity over 0.5 s: relative deviation < 1e-8 with RK4
  at 0.5 ms (measured 4e-11) and < 1e-4 with symplectic Euler at 0.25 ms (measured 1.5e-6);
- the wrist sensors against each arm's own dynamics (closed_chain.forward_dynamics): 1e-7
  relative to the wrench magnitude (measured ~1e-11: the Baumgarte term acts on the 1e-12 IK
  residual of the state, K_p · 1e-12 = 1e-8 m/s²; any wrong sign or lever shows at >= 1e-3);
- finite differences of the references: central, step 1e-5 s, so the truncation error is
  ~1e-10 · |third derivative| (the largest jerks are ~1e2), compared at 1e-6 absolute.
"""

import csv
import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from generator.description.system import load_system
from generator.reference import friction_torque
from generator.reference.closed_chain import ClosedChain, random_state, state_from_object
from generator.simulation import (
    EXPERIMENTS,
    Press,
    Roughness,
    Scale,
    Scenario,
    SensorNoise,
    SinusoidalSurface,
    Surface,
    Track,
    run,
    write_csv,
)
from generator.simulation.experiments.scenarios import MIN_SINGULAR, quintic
from generator.simulation.plant.environment import contact_kinematics
from generator.simulation.plant.pinocchio_plant import Plant

SYSTEM = load_system("dual_puma560_rod")
KP = np.tile([900.0, 900.0, 900.0, 200.0, 200.0, 200.0], 2)
KD = np.tile([60.0, 60.0, 60.0, 15.0, 15.0, 15.0], 2)


def stand_in_controller(scenario: Scenario, calls: list | None = None):
    """Joint PD towards the IK of the reference + static closed-chain compensation."""
    helper = Plant(scenario.system)
    last = {"q": None}

    def controller(t, theta, dtheta, f_h):
        if calls is not None:
            calls.append((t, f_h.copy()))
        m = scenario.motion(t)
        st = state_from_object(scenario.system, m.T, m.twist, q_start=last["q"])
        last["q"] = st.q
        return helper.hold_torque(theta) + KP * (st.q - theta) + KD * (st.qd - dtheta)

    return controller


# --------------------------------------------------------------------------------------------
# Plant


def test_friction_is_the_descriptions_smoothed_friction():
    plant = Plant(SYSTEM)
    qd = np.random.default_rng(0).uniform(-0.3, 0.3, SYSTEM.n)
    qd[[0, 7]] = [0.01, -0.02]  # inside the smoothing width
    expected = np.concatenate(
        [
            friction_torque(m.arm, qd[6 * i : 6 * i + 6], plant.coulomb_width)
            for i, m in enumerate(SYSTEM.arms)
        ]
    )
    np.testing.assert_allclose(plant.friction(qd), expected, rtol=1e-12, atol=1e-12)
    assert np.all(Plant(SYSTEM, friction=False).friction(qd) == 0.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_wrist_sensors_equal_the_arm_dynamics_wrenches(seed):
    """f_h from the constraint forces (hand frames) = closed_chain's f_hi from each arm's own
    dynamics (world, rotated into the hand frames), with friction, rotors, gravity and a scale
    pressing on the object; and the object's Newton–Euler equation holds with f_b and f_e."""
    rng = np.random.default_rng(seed)
    st = random_state(SYSTEM, rng)
    chain = ClosedChain(SYSTEM)
    T_a = chain.object_pose(st.q)
    p_e, _ = contact_kinematics(T_a, np.zeros(6), SYSTEM.contact.point)
    scale = Scale(height=float(p_e[2]) + 0.002, contact_point=SYSTEM.contact.point)
    plant = Plant(SYSTEM, environment=scale)
    q, v = plant.state(st.q, st.qd)
    tau = rng.uniform(-30.0, 30.0, SYSTEM.n)
    meas = plant.measure(q, v, tau)
    assert meas.wrench_env[2] > 5.0  # 2 mm into the scale (40 N + damping): it really acts
    dyn = chain.forward_dynamics(st.q, st.qd, tau - plant.friction(st.qd), f_e=-meas.wrench_env)
    assert all(dyn.from_arm_dynamics)
    for i in range(SYSTEM.r):
        R = chain.hand_pose(st.q, i)[:3, :3]
        f = dyn.hand_wrenches[i]
        expected = np.concatenate([R.T @ f[:3], R.T @ f[3:]])
        got = meas.f_h[6 * i : 6 * i + 6]
        assert np.abs(got - expected).max() <= 1e-7 * max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(meas.acceleration, dyn.a, atol=1e-7 * max(1, np.abs(dyn.a).max()))
    # Object: M_a ṡ_a + N_a = f_a + (environment wrench referred to O_a).
    m, I_body = SYSTEM.object.mass, SYSTEM.object.inertia
    R_a, w = T_a[:3, :3], st.s_a[3:]
    I_a = R_a @ I_body @ R_a.T
    lhs = np.concatenate(
        [m * dyn.sdot_a[:3] - m * SYSTEM.gravity, I_a @ dyn.sdot_a[3:] + np.cross(w, I_a @ w)]
    )
    F = meas.wrench_env[:3]
    env_at_a = np.concatenate([F, meas.wrench_env[3:] + np.cross(p_e - T_a[:3, 3], F)])
    np.testing.assert_allclose(meas.f_a + env_at_a, lhs, atol=1e-7 * np.abs(lhs).max())
    np.testing.assert_allclose(meas.f_r, meas.f_b[0] - meas.f_b[1], atol=1e-12)


def test_hold_torque_holds_the_chain_at_rest():
    st = state_from_object(SYSTEM, Scenario(SYSTEM, "track").T0, np.zeros(6))
    plant = Plant(SYSTEM)
    q, v = plant.state(st.q, st.qd)
    meas = plant.measure(q, v, plant.hold_torque(st.q))
    assert np.abs(meas.acceleration).max() < 1e-9
    assert np.abs(meas.f_r).max() < 1e-9  # W⁺ load sharing: no internal wrench


def test_baumgarte_pulls_a_violated_constraint_back():
    """A 0.1 mm / 1 mrad violation decays as ë + K_d ė + K_p e = 0 (ω = 100 rad/s, critically
    damped: e(t) = (1 + ωt) e^(−ωt) e(0), 4e-8 e(0) after 0.2 s; measured to 1e-5 of that law at
    10 ms) and stays without stabilisation."""
    st = state_from_object(SYSTEM, Scenario(SYSTEM, "track").T0, np.zeros(6))
    finals = {}
    for gains in ((1e4, 200.0), (0.0, 0.0)):
        plant = Plant(SYSTEM, baumgarte=gains)
        q, v = plant.state(st.q, st.qd)
        tau = plant.hold_torque(st.q)
        oq = plant.chain.object_q
        q[oq.start] += 1e-4
        quat = pin.Quaternion(q[oq][3:]) * pin.Quaternion(pin.exp3(np.array([0, 1e-3, 0])))
        q[oq.start + 3 : oq.stop] = quat.coeffs()
        assert plant.drift(q)[0].max() == pytest.approx(1e-4, rel=1e-6)
        for k in range(200):
            q, v = plant.step(q, v, tau, 1e-3)
            if k == 9 and gains[0] > 0:  # 10 ms: (1 + 1) e^(−1) of the initial violation
                np.testing.assert_allclose(plant.drift(q)[0], 1e-4 * 2 * np.exp(-1), rtol=1e-3)
        finals[gains] = plant.drift(q)
    pos, rot = finals[(1e4, 200.0)]
    assert pos.max() < 1e-10 and rot.max() < 1e-9
    pos, rot = finals[(0.0, 0.0)]
    assert pos.max() > 5e-5 and rot.max() > 5e-4


@pytest.mark.parametrize("integrator,h,bound", [("rk4", 5e-4, 1e-8), ("euler", 2.5e-4, 1e-4)])
def test_energy_is_conserved_without_torque_friction_and_gravity(integrator, h, bound):
    plant = Plant(SYSTEM, friction=False, gravity=False, integrator=integrator)
    st = random_state(SYSTEM, np.random.default_rng(3), speed=0.3, angular_speed=1.0)
    q, v = plant.state(st.q, st.qd)
    e0 = sum(plant.energy(q, v))
    assert e0 > 1.0  # really moving (J)
    dev = 0.0
    for _ in range(int(round(0.5 / h))):
        q, v = plant.step(q, v, np.zeros(SYSTEM.n), h)
        dev = max(dev, abs(sum(plant.energy(q, v)) - e0))
    assert dev / e0 < bound
    assert plant.drift(q)[0].max() < 1e-6


def test_closed_loop_run_keeps_the_chain_closed_and_samples_every_7_ms():
    """2 s of the track (rest, then the straight line) under the stand-in controller at 1 ms
    RK4: drift < 1e-6 m and 1e-6 rad; the controller is called at k·7 ms exactly, its torque
    held; the sensors it sees are the recorded ones; CSV written."""
    exp = Track(line_time=1.5)  # rest 0.5 s, the line from 0.5 s to 2 s
    scenario = Scenario(SYSTEM, exp)
    calls = []
    res = run(SYSTEM, scenario, stand_in_controller(scenario, calls), duration=2.0, dt_plant=1e-3)
    K = len(res["t"])
    assert K == round(2.0 / 0.007) == len(calls)
    np.testing.assert_allclose([c[0] for c in calls], 0.007 * np.arange(K), atol=1e-12)
    np.testing.assert_array_equal(np.array([c[1] for c in calls]), res["f_h"])
    assert float(res["max_drift_position"]) < 1e-6
    assert float(res["max_drift_rotation"]) < 1e-6
    # It really moved along the line: 0.1 m in x, within the stand-in controller's lag.
    assert res["p_a"][-1, 0] - res["p_a"][0, 0] > 0.08
    assert np.abs(res["p_a"][:, :3] - res["z_d"][:, :3]).max() < 0.02
    assert np.all(res["f_e"] == 0.0) and np.all(res["contact_force"] == 0.0)
    assert res["f_r"].shape == (K, 6) and res["f_h"].shape == (K, 12)


def test_run_with_a_scale_reports_its_force_and_noisy_sensors(tmp_path):
    scenario = Scenario(SYSTEM, Press())
    bias = np.array([0.5, -0.3, 0.2, 0.01, 0.02, -0.01])
    res = run(
        SYSTEM,
        scenario,
        stand_in_controller(scenario),
        duration=0.7,
        noise=SensorNoise(force_std=0.0, moment_std=0.0, bias=bias),
    )
    np.testing.assert_allclose(
        res["f_h"] - res["f_h_true"], np.tile(bias, (len(res["t"]), 2)), atol=1e-12
    )
    # The stand-in's IK targets follow z_d = z0 − F/k down, so the rod really presses.
    assert res["contact_force"][-1] > 2.0
    np.testing.assert_allclose(res["f_e"][:, 2], -res["contact_force"], atol=1e-12)
    assert np.all(res["f_e"][:, [0, 1, 3, 4, 5]] == 0.0)
    path = write_csv(res, tmp_path / "press.csv")
    with path.open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[0] == "t" and "f_e_2" in header and "contact_force" in header
    assert "tau_11" in header and "max_drift_position" not in header
    assert len(rows) == len(res["t"]) + 1
    j = header.index("f_e_2")
    np.testing.assert_allclose([float(r[j]) for r in rows[1:]], res["f_e"][:, 2], rtol=0, atol=0)


def test_sliding_on_a_rough_surface_with_friction_keeps_the_chain_closed():
    """2.5 s of ``surface`` (push ramp, then sliding from 1 s) on the rough surface with μ = 0.3:
    the contact and friction act, the constraint drift stays < 1e-6 m / rad."""
    scenario = Scenario(SYSTEM, Surface(friction=0.3, roughness=Roughness(seed=1)))
    res = run(SYSTEM, scenario, stand_in_controller(scenario), duration=2.5)
    assert float(res["max_drift_position"]) < 1e-6
    assert float(res["max_drift_rotation"]) < 1e-6
    sliding = res["t"] > 1.3
    assert res["contact_force"][sliding].max() > 1.0
    assert np.abs(res["f_e"][sliding, 0]).max() > 0.1  # friction (and slope) along x
    assert np.all(np.isfinite(res["tau"]))


def test_sensor_noise_statistics():
    apply = SensorNoise(force_std=0.5, moment_std=0.02, seed=7).sampler(2)
    x = np.array([apply(np.zeros(12)) for _ in range(4000)])
    std = x.std(axis=0)
    np.testing.assert_allclose(std, np.tile([0.5] * 3 + [0.02] * 3, 2), rtol=0.06)
    assert np.abs(x.mean(axis=0)).max() < 0.05
    y = SensorNoise(force_std=0.5, moment_std=0.02, seed=7).sampler(2)
    np.testing.assert_array_equal(y(np.zeros(12)), x[0])  # seeded


def test_dt_ratio_must_be_an_integer():
    with pytest.raises(ValueError, match="integer"):
        run(SYSTEM, "track", lambda *a: np.zeros(12), duration=0.01, dt_plant=0.003)


# --------------------------------------------------------------------------------------------
# Environments


def _pose(rpy=(0.1, -0.2, 0.3), p=(0.05, -0.02, 0.3)):
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    T[:3, 3] = p
    return T


def test_contact_point_kinematics():
    T = _pose()
    s_a = np.array([0.1, -0.2, 0.05, 0.3, -0.1, 0.7])
    c = np.array([0.02, 0.0, -0.01])
    p_e, v_e = contact_kinematics(T, s_a, c)
    np.testing.assert_allclose(p_e, T[:3, 3] + T[:3, :3] @ c, atol=1e-15)
    np.testing.assert_allclose(v_e, s_a[:3] + np.cross(s_a[3:], T[:3, :3] @ c), atol=1e-15)


def test_scale_is_a_unilateral_spring_damper_along_z():
    c = np.array([0.0, 0.0, -0.01])
    T = _pose(rpy=(0, 0, 0), p=(0.0, 0.0, 0.3))  # O_e at z = 0.29
    scale = Scale(height=0.291, contact_point=c)  # 1 mm compression
    assert scale.stiffness == 2e4 and scale.damping == 200.0
    for vz in (0.0, -0.002, 0.003):  # moving down compresses: δ̇ = −ż
        w = scale.wrench(T, np.array([0.3, -0.1, vz, 0.0, 0.0, 0.0]))
        np.testing.assert_allclose(w, [0, 0, 2e4 * 1e-3 + 200.0 * (-vz), 0, 0, 0], atol=1e-12)
    # Pulling out fast: k δ + c δ̇ < 0 is clamped (the scale never pulls).
    assert scale.wrench(T, np.array([0, 0, 0.2, 0, 0, 0]))[2] == 0.0
    # Above the scale: nothing.
    assert np.all(Scale(height=0.289, contact_point=c).wrench(T, np.zeros(6)) == 0.0)
    st = scale.contact(T, np.zeros(6))
    assert st.penetration == pytest.approx(1e-3) and st.normal_force == pytest.approx(20.0)


def test_sinusoidal_surface_normal_force_and_friction():
    surf = SinusoidalSurface(
        z0=0.0, amplitude=0.01, wavelength=0.25, x0=0.02, contact_point=np.zeros(3)
    )
    x = 0.07
    h, dh, ddh = surf.profile(x)
    k = 2 * np.pi / 0.25
    assert h == pytest.approx(0.01 * np.sin(k * 0.05))
    assert dh == pytest.approx(0.01 * k * np.cos(k * 0.05))
    n = surf.normal(x)
    assert n @ np.array([1.0, 0.0, dh]) == pytest.approx(0.0, abs=1e-15)  # ⟂ the tangent
    assert n[2] > 0 and np.linalg.norm(n) == pytest.approx(1.0)
    depth = 0.0005  # vertically below the surface
    T = _pose(rpy=(0, 0, 0), p=(x, 0.1, h - depth))
    v = np.array([0.05, 0.02, -0.01])
    w = surf.wrench(T, np.r_[v, 0, 0, 0])
    delta = depth / np.sqrt(1 + dh * dh)
    rate = -n @ v
    fn = 2e4 * delta + 200.0 * rate
    np.testing.assert_allclose(w, np.r_[fn * n, 0, 0, 0], atol=1e-12)
    # Friction: −μ F_n tanh(|v_t|/w) v̂_t added, tangential.
    rough = dataclasses.replace(surf, friction=0.3)
    wf = rough.wrench(T, np.r_[v, 0, 0, 0])
    vt = v - (n @ v) * n
    ft = -0.3 * fn * np.tanh(np.linalg.norm(vt) / 5e-3) * vt / np.linalg.norm(vt)
    np.testing.assert_allclose(wf[:3], fn * n + ft, atol=1e-12)
    assert wf[:3] @ n == pytest.approx(fn)
    # Apart: nothing.
    T[2, 3] = h + 1e-4
    assert np.all(surf.wrench(T, np.r_[v, 0, 0, 0]) == 0.0)


def test_roughness_is_bounded_seeded_and_differentiated():
    rough = Roughness(seed=4)
    a, lam, phi = rough.components()
    assert np.sum(np.abs(a)) == pytest.approx(2e-4) and len(a) == 3
    surf = SinusoidalSurface(z0=0.1, amplitude=0.0, wavelength=0.2, roughness=rough)
    xs = np.linspace(-0.3, 0.3, 3001)
    rho = np.array([surf.height(x) - 0.1 for x in xs])
    assert np.abs(rho).max() <= 2e-4 + 1e-15 and np.abs(rho).max() > 1e-4
    assert surf.height(0.05, rough=False) == pytest.approx(0.1)
    np.testing.assert_array_equal(Roughness(seed=4).components()[0], a)
    assert not np.allclose(Roughness(seed=5).components()[2], phi)
    eps = 1e-7
    for x in (-0.1, 0.013, 0.2):
        h, dh, ddh = surf.profile(x)
        assert (surf.profile(x + eps)[0] - surf.profile(x - eps)[0]) / (2 * eps) == pytest.approx(
            dh, abs=1e-6
        )
        assert (surf.profile(x + eps)[1] - surf.profile(x - eps)[1]) / (2 * eps) == pytest.approx(
            ddh, abs=1e-3 * max(1.0, abs(ddh))
        )


# --------------------------------------------------------------------------------------------
# Experiments


def _fd_check(scenario: Scenario, times, h=1e-5, tol=1e-6):
    for t in times:
        m = scenario.motion(t)
        mp, mm = scenario.motion(t + h), scenario.motion(t - h)
        np.testing.assert_allclose((mp.p - mm.p) / (2 * h), m.v, atol=tol)
        np.testing.assert_allclose((mp.v - mm.v) / (2 * h), m.a, atol=tol)
        np.testing.assert_allclose((mp.w - mm.w) / (2 * h), m.alpha, atol=tol)
        # ω in world axes: R(t + h) R(t − h)ᵀ = exp(2h [ω]×) + O(h³)
        np.testing.assert_allclose(pin.log3(mp.R @ mm.R.T) / (2 * h), m.w, atol=tol)
        r, rp, rm = scenario.references(t), scenario.references(t + h), scenario.references(t - h)
        np.testing.assert_allclose((rp.u_d - rm.u_d) / (2 * h), r.du_d, atol=tol)
        np.testing.assert_allclose((rp.z_d[:3] - rm.z_d[:3]) / (2 * h), r.u_d[:3], atol=tol)


def _boundaries(exp) -> list[float]:
    if isinstance(exp, Track):
        t1, t2, t3, t4 = exp._times()
        return [
            t1,
            t1 + exp.line_time,
            t2,
            t2 + exp.circle_time,
            t3,
            t3 + exp.rotation_time,
            t4,
            t4 + exp.rotation_time,
        ]
    if isinstance(exp, Press):
        return [exp.settle, exp.settle + exp.ramp]
    return [exp.settle, exp.settle + exp.ramp, exp.slide_start, exp.slide_start + exp.slide_time]


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_references_are_continuous_with_analytic_derivatives(name):
    scenario = Scenario(SYSTEM, name)
    exp = scenario.experiment
    T = scenario.duration
    rng = np.random.default_rng(0)
    bounds = _boundaries(exp)
    _fd_check(
        scenario,
        list(rng.uniform(0.01, T - 0.01, 40))
        + [b + 3e-5 for b in bounds]
        + [b - 3e-5 for b in bounds],
    )
    # Continuity across every segment boundary (value jumps at most ~ slope · 2e-9 s).
    for b in bounds:
        lo, hi = scenario.references(b - 1e-9), scenario.references(b + 1e-9)
        for f in ("z_d", "u_d", "du_d", "h_d"):
            assert np.abs(getattr(hi, f) - getattr(lo, f)).max() < 1e-6, (b, f)
    # Sizes and the zero internal parts; the start at rest at T0.
    r0 = scenario.references(0.0)
    for f in ("z_d", "u_d", "du_d", "h_d"):
        v = getattr(r0, f)
        assert v.shape == (6 * SYSTEM.r,) and np.all(v[6:] == 0.0)
    np.testing.assert_allclose(r0.z_d[:3], scenario.T0[:3, 3], atol=1e-15)
    np.testing.assert_allclose(r0.z_d[3:6], pin.log3(scenario.T0[:3, :3]), atol=1e-15)
    assert np.all(r0.u_d == 0.0) and np.all(r0.du_d == 0.0) and np.all(r0.h_d == 0.0)
    # Every experiment ends at rest.
    end = scenario.references(T)
    assert np.all(end.u_d == 0.0) and np.all(end.du_d == 0.0)


def test_desired_contact_wrench_sign_and_level():
    # z is up; the object pushes the scale/surface down: f_e = (0, 0, −F).
    for exp, F in ((Press(), 20.0), (Surface(), 9.8)):
        sc = Scenario(SYSTEM, exp)
        h = sc.references(sc.duration - 0.01).h_d
        np.testing.assert_allclose(h, np.r_[0, 0, -F, np.zeros(9)], atol=1e-12)
        assert sc.references(1.0).h_d[2] == pytest.approx(-F)  # reached by 1 s
    assert np.all(Scenario(SYSTEM, Track()).references(3.0).h_d == 0.0)


def test_track_geometry():
    sc = Scenario(SYSTEM, Track())
    exp = sc.experiment
    t1, t2, t3, t4 = exp._times()
    p0 = sc.T0[:3, 3]
    p1 = sc.motion(t2).p
    np.testing.assert_allclose(p1 - p0, exp.line, atol=1e-15)
    centre = p1 - exp.circle_radius * np.array([1.0, 0.0, 0.0])
    for t in np.linspace(t2, t2 + exp.circle_time, 25):
        m = sc.motion(t)
        assert np.linalg.norm(m.p - centre) == pytest.approx(exp.circle_radius, abs=1e-12)
        assert m.p[1] == pytest.approx(p1[1], abs=1e-15)  # in the vertical x–z plane
        np.testing.assert_allclose(m.R, sc.T0[:3, :3], atol=1e-15)  # the rod stays level
    mid = sc.motion(t3 + exp.rotation_time + exp.rest / 2)
    angle = np.linalg.norm(pin.log3(mid.R @ sc.T0[:3, :3].T))
    assert np.degrees(angle) == pytest.approx(exp.rotation_angle)
    np.testing.assert_allclose(mid.p, p1, atol=1e-15)  # the axis passes through O_a
    np.testing.assert_allclose(sc.motion(sc.duration).R, sc.T0[:3, :3], atol=1e-12)


def test_surface_reference_follows_the_nominal_surface():
    exp = Surface(roughness=Roughness(seed=2))
    sc = Scenario(SYSTEM, exp)
    surf = sc.environment
    offset = sc.T0[:3, :3] @ SYSTEM.contact.point
    k = exp.stiffness
    for t in np.linspace(exp.slide_start, exp.slide_start + exp.slide_time, 9):
        m = sc.motion(t)
        x_e = m.p[0] + offset[0]
        assert m.p[2] + offset[2] == pytest.approx(
            surf.height(x_e, rough=False)
            + (surf.height(surf.x0) - surf.height(surf.x0, False))
            - exp.push(t)[0] / k,
            abs=1e-12,
        )
    end = sc.motion(exp.slide_start + exp.slide_time)
    assert end.p[0] - sc.T0[0, 3] == pytest.approx(exp.travel)


@pytest.mark.parametrize(
    "exp",
    [Track(), Press(), Surface(), Surface(roughness=Roughness(), friction=0.2)],
    ids=["track", "press", "surface", "surface-rough"],
)
def test_start_state_and_environment_placement(exp):
    sc = Scenario(SYSTEM, exp)
    st = sc.start_state()
    chain = ClosedChain(SYSTEM)
    for i in range(SYSTEM.r):
        np.testing.assert_allclose(chain.object_pose(st.q, i), sc.T0, atol=1e-10)
    assert np.all(st.qd == 0.0) and np.all(st.s_a == 0.0)
    for i, m in enumerate(SYSTEM.arms):
        q = st.q[6 * i : 6 * i + 6]
        assert np.all(q > m.arm.lower) and np.all(q < m.arm.upper)
    env = sc.environment
    if isinstance(exp, Track):
        assert env is None
        return
    c = env.contact(sc.T0, np.zeros(6))
    assert abs(c.penetration) < 1e-12 and c.normal_force < 1e-7  # touching, no force


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_paths_stay_inside_the_limits_and_away_from_singularities(name):
    check = Scenario(SYSTEM, name).check_path(samples=150)
    assert check.error is None
    assert len(check.t) == 150
    assert check.min_singular.min() > MIN_SINGULAR
    assert check.limit_margin.min() > np.radians(10.0)
    assert check.ok


def test_quintic_blend():
    assert quintic(-1.0, 0.0, 2.0) == (0.0, 0.0, 0.0)
    assert quintic(3.0, 0.0, 2.0) == (1.0, 0.0, 0.0)
    s, ds, dds = quintic(1.0, 0.0, 2.0)
    assert s == pytest.approx(0.5) and ds == pytest.approx(30 / 16 / 2) and dds == 0.0


def test_compressed_track_keeps_every_segment_and_its_accelerations():
    """``Track.compressed(k)``: the reference at k·t has the full track's accelerations at t
    (linear and angular, exactly: A k² / (k T)²), k times its speeds, and every segment in
    k times the time."""
    full = Track()
    k = 0.4
    short = full.compressed(k)
    assert short.duration == pytest.approx(k * full.duration)
    T0 = np.eye(4)
    for t in np.linspace(0.0, full.duration, 401):
        a, b = full.motion(t, T0), short.motion(k * t, T0)
        np.testing.assert_allclose(b.a, a.a, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(b.alpha, a.alpha, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(b.v, k * a.v, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(b.w, k * a.w, rtol=1e-9, atol=1e-12)
    moving = [bool(np.linalg.norm(short.motion(t, T0).v) > 0) for t in np.linspace(0, 4, 81)]
    assert moving[0] is False and any(moving)  # starts at rest, then moves
    with pytest.raises(ValueError, match="compression factor"):
        full.compressed(0.0)


def test_rigid_rk4_substeps_keep_a_light_flanges_friction_stable():
    """The rigid plant's explicit RK4 takes as many substeps as its fastest mode needs
    (``integrators.rk4_substeps``). On two xArm 7 holding a box the smooth Coulomb law's slope at
    rest over the flanges' 1.3e-4 kg m² is a 1.5e4 s⁻¹ mode: one 1 ms step per step turned the
    box at 0.3 rad/s within 7 ms from an exact equilibrium. With the substeps the equilibrium
    holds to rounding (the hold torques give zero acceleration; 1e-9 rad/s is 1e8 times below
    what the plain steps gave), and the presets keep one substep (their fastest mode is the
    constraint stabilisation's 200 s⁻¹), so their runs are unchanged."""
    from generator.simulation.experiments.scenarios import Scenario, experiment_by_name
    from generator.simulation.plant.integrators import rk4_substeps

    from helpers import ROOT

    for name, substeps in (
        (ROOT / "examples" / "systems" / "xarm7_pair_box.closed.toml", None),
        ("dual_puma560_rod", 1),
    ):
        system = load_system(name)
        plant = Plant(system)
        theta = np.asarray(Scenario(system, experiment_by_name("track")).start_state().q)
        q, v = plant.state(theta, np.zeros(plant.n))
        hold = plant.hold_torque(theta)
        n = rk4_substeps(plant, q, v, hold, 1e-3)
        if substeps is not None:
            assert n == substeps
            continue
        assert n >= 8, n  # the mode needs h <= 1.5 / 1.5e4 s
        for _ in range(7):
            q, v = plant.step(q, v, hold, 1e-3)
        assert float(np.max(np.abs(plant.object_twist(q, v)))) < 1e-9
