"""The MuJoCo plant against the Pinocchio plant, open loop (issue 12, part 2).

Both plants run on ``mjcf.realizable_system(preset)``: the PUMA 560 preset's elbow inertia
breaks the triangle inequality, which MuJoCo refuses (mjcf docstring); the comparison is of
two simulators on one physical model. Tolerances, and why:

- rest wrenches at the first sample: MuJoCo's weld is a soft constraint whose force at a
  given state is the fraction d (impedance, 0.9999 by default) of the rigid one plus its
  regularisation, so the wrist wrenches differ by ≈ (1 − d)·|f| (0.0003 N of 7.4 N measured);
  tolerance 10 (1 − d) max|f|. After 50 ms at rest the soft weld has settled to its static
  sag (≈ a tc², nanometres) and the wrenches agree to 1e-4 N.
- torque step (0.15 s, friction off, 41 mm of motion): the object's position error is the
  weld's softness (shrinking with its time constant tc: 16, 8, 4 ms → 2.7e-4, 7.3e-5,
  2.9e-5 m at a 62.5 µs physics step) plus the first-order error of the physics step (at
  tc = 2 ms: 7.2e-5, 3.7e-5, 2.0e-5 m at 0.25, 0.125, 0.0625 ms). Checked: each halving of tc
  cuts the error by ≥ 2×, halving the step by ≥ 1.6×, and tc 2 ms at the default 0.25 ms
  step is within 0.3 % of the motion (the default tc, 1 ms, is as close: 7.0e-5 m).
- with friction: MuJoCo's dry friction (soft constraint) is not the Pinocchio plant's tanh
  smoothing; against the Pinocchio plant with w = 0.01 rad/s the error is 5 % of the motion;
  tolerance 10 %.
- compliant grasp: at the static sag (each spring stretched by (m g / r)/k_t) the springs'
  resultant is −m g to round-off and the chain does not accelerate; under the torque step
  the compliant plant approaches the (stiff) weld plant as k grows (k × 1, × 4: 1.9 %, 0.4 %
  of the motion over 50 ms); the explicit spring needs a 5 µs physics step, hence 50 ms.
"""

from __future__ import annotations

from pathlib import Path

import mujoco  # a dependency: a broken install fails here, it does not skip
import numpy as np
import pytest

from generator.description.system import load_system
from generator.simulation.experiments import harness as experiments
from generator.simulation.plant.mjcf import (
    DEFAULT_WELD_SOLIMP,
    realizable,
    realizable_system,
    system_mjcf,
)
from generator.simulation.plant.mujoco_plant import Compliance, MujocoPlant
from generator.simulation.plant.pinocchio_plant import Plant

H = 1e-3  # the loop's plant step (run's dt_plant)


@pytest.fixture(scope="module")
def rod():
    return realizable_system(load_system("dual_puma560_rod"))


@pytest.fixture(scope="module")
def plate():
    return realizable_system(load_system("triple_puma560_plate"))


def _step_torque(system, tau0):
    """The hold torque plus a step on a few joints of arms 0 and 1 (N m)."""
    tau = tau0.copy()
    tau[[1, 2, 4, 7, 8]] += [20.0, -10.0, 3.0, 15.0, 8.0]
    return tau


def _trajectory(plant, theta, tau, duration, h=H):
    q, v = plant.state(theta, np.zeros(len(theta)))
    n = len(theta)
    X = [q[n : n + 3].copy()]
    for _ in range(int(round(duration / h))):
        q, v = plant.step(q, v, tau, h)
        X.append(q[n : n + 3].copy())
    return np.array(X), q, v


# ------------------------------------------------------------------------------------ MJCF
def test_realizable_changes_only_the_elbow():
    raw = load_system("dual_puma560_rod")
    fixed = realizable_system(raw)
    changed = [
        (i, k)
        for i, (a, b) in enumerate(zip(raw.arms, fixed.arms, strict=True))
        for k, (ja, jb) in enumerate(zip(a.arm.joints, b.arm.joints, strict=True))
        if not np.array_equal(ja.link.inertia, jb.link.inertia)
    ]
    assert changed == [(0, 2), (1, 2)]
    lam = np.linalg.eigvalsh(fixed.arms[0].arm.joints[2].link.inertia)
    assert lam[0] + lam[1] >= lam[2]
    np.testing.assert_allclose(realizable(np.diag([1.0, 2.0, 2.5])), np.diag([1.0, 2.0, 2.5]))


@pytest.mark.parametrize("name", ["dual_puma560_rod", "triple_puma560_plate"])
def test_mjcf_compiles_and_welds_close_at_home(name):
    system = load_system(name)
    m = mujoco.MjModel.from_xml_string(system_mjcf(system))
    d = mujoco.MjData(m)
    assert (m.nq, m.nv, m.neq) == (system.n + 7, system.n + 6, system.r)
    d.qpos[: system.n] = system.home
    mujoco.mj_forward(m, d)  # qpos0 of the object is arm 0's home grasp
    assert np.abs(d.efc_pos[: d.nefc][d.efc_type[: d.nefc] == 0]).max() < 1e-12
    np.testing.assert_allclose(m.opt.gravity, system.gravity)
    # rotor inertia and the Coulomb split reach the joints
    j = system.arms[0].arm.joints[0]
    assert m.dof_armature[0] == pytest.approx(j.armature)
    assert m.dof_frictionloss[0] == pytest.approx(0.5 * (j.coulomb[0] - j.coulomb[1]))
    assert m.dof_damping[0] == pytest.approx(j.viscous)


def test_state_layout_matches_pinocchio_plant(rod):
    P, M = Plant(rod), MujocoPlant(rod)
    rng = np.random.default_rng(1)
    theta = rod.home + 0.05 * rng.standard_normal(rod.n)
    dtheta = 0.3 * rng.standard_normal(rod.n)
    qp, vp = P.state(theta, dtheta)
    qm, vm = M.state(theta, dtheta)
    np.testing.assert_allclose(qm, qp, atol=1e-12)
    np.testing.assert_allclose(vm, vp, atol=1e-12)
    np.testing.assert_allclose(M.hold_torque(theta), P.hold_torque(theta), atol=1e-10)
    kp, pp = P.energy(qp, vp)
    km, pm = M.energy(qm, vm)
    assert km == pytest.approx(kp, rel=1e-9) and pm == pytest.approx(pp, rel=1e-9)
    qpos, qvel = M.to_mujoco(qm, vm)
    back = M.from_mujoco(qpos, qvel)
    np.testing.assert_allclose(back[0], qm, atol=1e-15)
    np.testing.assert_allclose(back[1], vm, atol=1e-14)


# ------------------------------------------------------------------------- (i) rest wrenches
@pytest.mark.parametrize("which", ["rod", "plate"])
def test_rest_wrenches_agree(which, rod, plate):
    system = rod if which == "rod" else plate
    P, M = Plant(system), MujocoPlant(system)
    theta = system.home
    tau0 = P.hold_torque(theta)
    qp, vp = P.state(theta, np.zeros(system.n))
    ref = P.measure(qp, vp, tau0).f_h
    qm, vm = M.state(theta, np.zeros(system.n))
    first = M.measure(qm, vm, tau0).f_h
    tol = 10.0 * (1.0 - DEFAULT_WELD_SOLIMP[0]) * np.abs(ref).max()
    assert np.abs(first - ref).max() < tol
    q, v = qm, vm
    for _ in range(50):
        q, v = M.step(q, v, tau0, H)
    settled = M.measure(q, v, tau0)
    assert np.abs(settled.f_h - ref).max() < 1e-4
    # the hands carry the weight, no more
    np.testing.assert_allclose(settled.f_a[:3], -system.object.mass * system.gravity, atol=1e-4)


# -------------------------------------------------------------------------- (ii) torque step
def test_torque_step_converges_as_weld_stiffens(rod):
    P = Plant(rod, friction=False)
    tau = _step_torque(rod, P.hold_torque(rod.home))
    Xp, _, _ = _trajectory(P, rod.home, tau, 0.15)
    motion = np.linalg.norm(Xp[-1] - Xp[0])
    assert motion > 0.02

    def error(tc, ts):
        M = MujocoPlant(rod, friction=False, weld_solref=(tc, 1.0), timestep=ts)
        return np.linalg.norm(_trajectory(M, rod.home, tau, 0.15)[0] - Xp, axis=1).max()

    # the weld's softness: tc 16, 8, 4 ms at a fine physics step (62.5 µs)
    soft = [error(tc, 6.25e-5) for tc in (0.016, 0.008, 0.004)]
    assert soft[0] > 2.0 * soft[1] > 4.0 * soft[2]
    # the physics step's first-order error at tc = 2 ms: 0.25, 0.125 ms
    steps = [error(0.002, ts) for ts in (2.5e-4, 1.25e-4)]
    assert steps[0] > 1.6 * steps[1]
    assert steps[0] < 0.003 * motion  # 0.17 % of the motion


def test_torque_step_agrees_on_plate(plate):
    P = Plant(plate, friction=False)
    tau = _step_torque(plate, P.hold_torque(plate.home))
    Xp, _, _ = _trajectory(P, plate.home, tau, 0.1)
    M = MujocoPlant(plate, friction=False)
    Xm, _, _ = _trajectory(M, plate.home, tau, 0.1)
    motion = np.linalg.norm(Xp[-1] - Xp[0])
    assert np.linalg.norm(Xm - Xp, axis=1).max() < 0.005 * motion


def test_torque_step_with_friction(rod):
    P = Plant(rod, coulomb_width=0.01)
    tau = _step_torque(rod, P.hold_torque(rod.home))
    Xp, _, _ = _trajectory(P, rod.home, tau, 0.15, h=2.5e-4)
    Xp = Xp[::4]
    Xm, _, _ = _trajectory(MujocoPlant(rod), rod.home, tau, 0.15)
    motion = np.linalg.norm(Xp[-1] - Xp[0])
    assert np.linalg.norm(Xm - Xp, axis=1).max() < 0.10 * motion


# ---------------------------------------------------------------------- (iii) compliant grasp
def test_compliant_equilibrium_at_static_sag(rod):
    C = MujocoPlant(rod, grasp="compliant")
    k_t = C.compliance_gains[0]
    theta = rod.home
    tau0 = C.hold_torque(theta)
    q, v = C.state(theta, np.zeros(rod.n))
    weight = rod.object.mass * np.asarray(rod.gravity)
    q = q.copy()
    q[rod.n : rod.n + 3] += weight / (rod.r * k_t)  # each spring stretched by (m g / r)/k_t
    meas = C.measure(q, v, tau0)
    np.testing.assert_allclose(meas.f_a[:3], -weight, atol=1e-7)  # k_t · 1e-13 m round-off
    np.testing.assert_allclose(meas.f_a[3:], 0.0, atol=1e-9)
    assert np.abs(meas.acceleration).max() < 1e-6
    # the same wrist wrenches as the weld plant's at rest, to the sag's effect
    W = MujocoPlant(rod)
    ref = W.measure(*W.state(theta, np.zeros(rod.n)), tau0).f_h
    assert np.abs(meas.f_h - ref).max() < 1e-3


def test_compliant_approaches_weld_as_stiffness_grows(rod):
    W = MujocoPlant(rod, friction=False, weld_solref=(0.001, 1.0))
    tau = _step_torque(rod, W.hold_torque(rod.home))
    Xw, _, _ = _trajectory(W, rod.home, tau, 0.05)
    motion = np.linalg.norm(Xw[-1] - Xw[0])
    errors = []
    for factor in (1.0, 4.0):
        C = MujocoPlant(
            rod, friction=False, grasp="compliant", compliance=Compliance().scaled(factor)
        )
        Xc, _, _ = _trajectory(C, rod.home, tau, 0.05)
        errors.append(np.linalg.norm(Xc - Xw, axis=1).max())
    assert errors[1] < 0.5 * errors[0]
    assert errors[0] < 0.03 * motion and errors[1] < 0.01 * motion


def test_compliant_step_resolves_fastest_mode(rod):
    C = MujocoPlant(rod, grasp="compliant")
    k_t, k_r, c_t, c_r = C.compliance_gains
    assert c_t == pytest.approx(2 * 0.1 * np.sqrt(1e6 * rod.object.mass))
    assert c_r == pytest.approx(2 * 0.1 * np.sqrt(1e4 * np.trace(rod.object.inertia) / 3))
    # the rod's axial moment I_xx against 2 springs: J λ² + 2 c_r λ + 2 k_r = 0, the fast
    # real root ≈ −1.8e5 s⁻¹ (the spec's c_r is set on the mean moment, 2400× I_xx)
    J = rod.object.inertia[0, 0]
    b, c = 2 * c_r / J, 2 * k_r / J
    fast = 0.5 * (b + np.sqrt(b * b - 4 * c))
    assert 1.7e5 < fast < 1.9e5
    assert C.physics_step * fast <= 1.0 + 1e-9
    assert C.timestep / C.physics_step == pytest.approx(round(C.timestep / C.physics_step))


# -------------------------------------------------------------------------- the loop drives it
def test_run_drives_the_mujoco_plant(rod):
    """``experiments.run(..., plant="mujoco")`` builds the MuJoCo plant through
    ``PLANT_FACTORIES`` and drives it like the Pinocchio plant."""
    system = load_system("dual_puma560_rod")
    holder = {}

    def controller(t, theta, dtheta, f_h):
        if "tau" not in holder:
            holder["tau"] = MujocoPlant(system).hold_torque(theta)
        return holder["tau"]

    res = experiments.run(system, "press", controller, duration=0.07, plant="mujoco")
    assert res["theta"].shape == (10, system.n)
    assert np.abs(res["p_a"] - res["p_a"][0]).max() < 1e-4
    assert res["max_drift_position"] < 1e-6
    np.testing.assert_allclose(res["quat_a"][0], [0, 0, 0, 1], atol=1e-9)


# ------------------------------------------------------------- a light, heavily damped joint
def _held_speed(plant, system, seconds: float) -> float:
    """max |θ̇| after holding ``system`` at home under its hold torques, open loop, 1 ms at a
    time (the control period's hold), or ∞ once it runs away."""
    theta = np.asarray(system.home, dtype=float)
    q, v = plant.state(theta, np.zeros_like(theta))
    tau = plant.hold_torque(theta)
    for _ in range(round(seconds / 1e-3)):
        q, v = plant.step(q, v, tau, 1e-3)
        if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > 1e3:
            return np.inf
    return float(np.max(np.abs(v[: plant.n])))


def test_physics_step_resolves_a_light_damped_joint(monkeypatch):
    """Two xArm 7 (URDF friction, doubled by the realistic profile; 1.4e-4 kg m² and no rotor on
    the flanges) on the soft weld: the joints' damping mode λ_d ≈ 3.2e4 s⁻¹ cuts the physics
    step from 0.1 ms to 25 µs (h λ_d ≤ 1), where the hold stays at rest. Left at 0.1 ms (the
    rule switched off) the same hold runs away within a second (measured: at 0.73 s), so the
    rule is what holds it. The presets keep their step: their λ_d ≤ 10 s⁻¹."""
    from generator.simulation.plant import mujoco_plant as mp
    from generator.simulation.plant.profile import PlantProfile

    profile = PlantProfile.realistic(0)
    systems = Path(__file__).parents[1] / "examples" / "systems"
    xarm = load_system(str(systems / "xarm7_pair_box.closed.toml"))
    plant_system = profile.plant_system(xarm)
    plant = mp.mujoco_plant(plant_system, profile=profile)
    assert plant.timestep == pytest.approx(1e-4)
    assert plant.physics_step == pytest.approx(2.5e-5)
    assert 3.0e4 < mp.STEP_FACTOR / plant.damping_stable_step() < 3.4e4
    # at rest to 1e-8 rad/s: the hold torques balance to MuJoCo's solver tolerance
    assert _held_speed(plant, plant_system, 1.0) < 1e-8
    monkeypatch.setattr(mp, "STEP_FACTOR", 10.0)  # the rule off: the step stays 0.1 ms
    loose = mp.mujoco_plant(plant_system, profile=profile)
    assert loose.physics_step == pytest.approx(1e-4)
    assert _held_speed(loose, plant_system, 1.0) > 1.0
    monkeypatch.undo()
    for name in ("dual_puma560_rod", "dual_panda_rod"):
        system = load_system(name)
        preset = mp.mujoco_plant(profile.plant_system(system), profile=profile)
        assert preset.physics_step == preset.timestep
