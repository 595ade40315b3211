"""Redundant arms for real (issue 13, item 9): the forward dynamics of a closed chain whose arms
have more than six joints, against Pinocchio.

``SymbolicSystem.closed_chain_dynamics`` (docs/model.md#redundant-arms-forward-dynamics) must
give Pinocchio's ``constraintDynamics`` (6D rigid constraints between each hand and a
free-flyer object, ``generator.reference.closed_chain.ClosedChain``) on ``dual_panda_rod``
(7 + 7 joints) and on a UR5 + Panda system (6 + 7, built here from example-robot-data's URDFs),
at random consistent states with null-space joint velocities, with and without a contact
wrench: θ̈ of every arm, ṡ_a and the stick-tip wrenches.

Tolerance, from the conditioning: both sides solve the same linear KKT system K x = b,
x = [θ̈; ṡ_a; f_b1 … f_br], K = [[blockdiag(D, M_a), Gᵀ], [G, 0]], G = [blockdiag(J_bi), −1 ⊗ I6],
from independently computed data. A perturbation of relative size δ in K and b moves x by at
most κ∞(K) δ relative to |x|∞. The data are products and sums along chains of ≤ 7 joints
(D_i, E_i, J_i, J̇_iθ̇_i: ~n² = 50 rounded operations per entry on each side), so δ ≈ 1e2 ε; a
factor 10 over that covers the solves themselves: TOL = 1e3 κ∞(K) ε, with κ∞(K) computed at
each state from Pinocchio's own crba and frame Jacobians (1.5e2–2.5e2 here: TOL 3e-11 to
6e-11; the errors found are 1e-15 to 8e-13). Leaving the self-motion out (σ = 0 in equation (6),
the model before this) is off by 1 % to 62 % of the largest entry of ṡ_a at the same states.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from generator.description.arm import load_arm
from generator.description.system import ArmMount, ObjectDescription, load_system
from generator.model import forward_dynamics
from generator.model import grasp_matrices as gm
from generator.model.accuracy import worse
from generator.model.forward_dynamics import closed_chain_dynamics
from generator.model.symbolic_system import SymbolicSystem
from generator.reference.closed_chain import ClosedChain, place_bases, random_state, wrench_at
from generator.reference.models import ArmReference

from helpers import needs_gcc, pose_rpy

EPS = np.finfo(float).eps
KKT_FACTOR = 1e3
"""TOL = KKT_FACTOR κ∞(K) ε (module docstring)."""
SAMPLES = 6

UR5_TOML = """\
name = "ur5"
convention = "urdf"
source = "example-robot-data, ur_description/urdf/ur5_robot.urdf"
urdf = "example-robot-data:ur_description/urdf/ur5_robot.urdf"
base_link = "base_link"
tip_link = "tool0"
"""
UR5_HOME_DEG = (0.0, -100.0, 100.0, -90.0, -90.0, 0.0)
"""A UR5 configuration away from singularities (hand Jacobian singular values 1.83 … 0.24)."""


def ur5_panda_plate(folder) -> object:
    """A UR5 (6 joints) and a Panda (7) holding a 2 kg plate (0.4 x 0.3 x 0.02 m): the Panda
    as arm 0 of dual_panda_rod at its home, the UR5 holding the plate 0.3 m ahead of its tool
    flange, its base placed where the grasps close (``place_bases``)."""
    path = folder / "ur5.toml"
    path.write_text(UR5_TOML)
    ur5 = load_arm(path)
    panda_pair = load_system("dual_panda_rod")
    q_ur5 = np.radians(UR5_HOME_DEG)
    mount = ArmMount(arm=ur5, base=np.eye(4), grasp=pose_rpy([0, 90, 0], [0, 0, 0.3]), home=q_ur5)
    m, (a, b, c) = 2.0, (0.4, 0.3, 0.02)
    plate = ObjectDescription(
        mass=m, inertia=np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12
    )
    system = dataclasses.replace(
        panda_pair, name="ur5_panda_plate", arms=(panda_pair.arms[0], mount), object=plate
    )
    return place_bases(system, [panda_pair.arms[0].home, q_ur5])


@pytest.fixture(scope="module")
def systems(tmp_path_factory):
    return {
        "dual_panda_rod": load_system("dual_panda_rod"),
        "ur5_panda_plate": ur5_panda_plate(tmp_path_factory.mktemp("ur5")),
    }


def _tip_jacobians(chain: ClosedChain, q: np.ndarray) -> np.ndarray:
    """blockdiag(J_bi) (6r x n) from Pinocchio: the world-aligned Jacobian of each constraint
    frame (Σa as hand i holds it), i.e. of the stick tip O_bi = O_a."""
    model, data = chain.model, chain.model.createData()
    pin.computeJointJacobians(model, data, q)
    out = np.zeros((6 * chain.r, chain.n))
    for i, cm in enumerate(chain.constraint_models):
        placement = cm.joint1_placement
        local = placement.toActionMatrixInverse() @ pin.getJointJacobian(
            model, data, chain.last_joints[i], pin.LOCAL
        )
        rot = (data.oMi[chain.last_joints[i]] * placement).rotation
        out[6 * i : 6 * i + 6] = np.kron(np.eye(2), rot) @ local[:, : chain.n]
    return out


def _kkt_condition(chain: ClosedChain, q: np.ndarray, m_a: np.ndarray) -> float:
    """κ∞ of K = [[blockdiag(D, M_a), Gᵀ], [G, 0]] (module docstring), Pinocchio's D and G."""
    n, r = chain.n, chain.r
    mass = pin.crba(chain.model, chain.model.createData(), q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    inertia = np.zeros((n + 6, n + 6))
    inertia[:n, :n], inertia[n:, n:] = mass[:n, :n], m_a
    g = np.hstack([_tip_jacobians(chain, q), -np.tile(np.eye(6), (r, 1))])
    k = np.block([[inertia, g.T], [g, np.zeros((6 * r, 6 * r))]])
    return float(np.linalg.cond(k, np.inf))


def _torques(chain, state, rng):
    """Pinocchio's bias torques plus random ones of a few N m, so that the accelerations are of
    order 1 … 1e2 (raw random torques give 1e4 on the light wrists)."""
    q, v, _, _ = chain.full_state(state.q, state.qd)
    nle = pin.nonLinearEffects(chain.model, chain.model.createData(), q, v)[: chain.n]
    return nle + rng.uniform(-5.0, 5.0, chain.n)


def _error_and_tolerance(model, chain, state, tau, f_e, ours):
    """(|x − x_ref|∞ / |x_ref|∞, 1e3 κ∞(K) ε, Pinocchio's solution) for one state (module
    docstring): x = [θ̈; ṡ_a; f_b1 … f_br], ours from [f_a; f_r] by q_b = U [f_a; f_r]."""
    ref = chain.forward_dynamics(state.q, state.qd, tau, f_e)
    pairs = zip(ref.hand_wrenches, ref.hand_origins, strict=True)
    tips = [wrench_at(f, o, ref.T_a[:3, 3]) for f, o in pairs]
    x_ref = np.concatenate([ref.qdd, ref.sdot_a, *tips])
    u_mat = gm.numeric(gm.U(chain.r))
    x = np.concatenate([ours.qdd, ours.sdot_a, u_mat @ np.concatenate([ours.f_a, ours.f_r])])
    m_a = np.asarray(model.M_a(state.q))[:6, :6]
    tol = KKT_FACTOR * _kkt_condition(chain, ref.q, m_a) * EPS
    return float(np.abs(x - x_ref).max() / np.abs(x_ref).max()), tol, ref


@pytest.mark.parametrize("name", ["dual_panda_rod", "ur5_panda_plate"])
def test_forward_dynamics_matches_pinocchio(systems, name):
    """θ̈, ṡ_a and the tip wrenches of ``closed_chain_dynamics`` equal Pinocchio's
    constraintDynamics within 1e3 κ∞(K) ε relative to |x|∞ (module docstring)."""
    system = systems[name]
    model, chain = SymbolicSystem(system), ClosedChain(system)
    rng = np.random.default_rng(2026)
    for k in range(SAMPLES):
        state = random_state(system, rng, null_speed=0.5)
        tau = _torques(chain, state, rng)
        f_e = rng.uniform(-20.0, 20.0, 6) if k % 2 else None
        ours = model.closed_chain_dynamics(state.q, state.qd, tau, f_e)
        err, tol, ref = _error_and_tolerance(model, chain, state, tau, f_e, ours)
        assert err <= tol, f"{name}, state {k}: error {err:.3g} > {tol:.3g}"
        # the self-motion is really there, far above the tolerance: what σ = 0 left out
        jac = np.asarray(model.J(state.q))
        self_motion = ref.qdd - np.linalg.pinv(jac) @ (jac @ ref.qdd)
        assert np.abs(self_motion).max() > 1e-3 * np.abs(ref.qdd).max()


def test_six_joint_arms_through_the_same_elimination_match_pinocchio():
    """The elimination reduces to the six-joint case: on dual_puma560_rod (where
    closed_chain_dynamics keeps equation (6)) it matches Pinocchio as well."""
    system = load_system("dual_puma560_rod")
    model, chain = SymbolicSystem(system), ClosedChain(system)
    rng = np.random.default_rng(5)
    for k in range(3):
        state = random_state(system, rng)
        tau = _torques(chain, state, rng)
        f_e = rng.uniform(-20.0, 20.0, 6)
        ours = forward_dynamics._by_elimination(
            model, state.q, state.qd, tau, f_e, model.payload_default
        )
        err, tol, _ = _error_and_tolerance(model, chain, state, tau, f_e, ours)
        assert err <= tol, f"state {k}: error {err:.3g} > {tol:.3g}"


def test_fewer_than_six_joints_is_a_clear_error():
    system = load_system("dual_panda_rod")
    model = SymbolicSystem(system)
    with pytest.raises(ValueError, match=r"arms \[1\] have fewer than six joints"):
        closed_chain_dynamics(model, (7, 5), np.zeros(14), np.zeros(14), np.zeros(14))


# --------------------------------------------------------------------------------------------
# The runtime's null-space posture term (multiarm_runtime.h, docs/model.md#null-space-posture-term)

NS_KP, NS_KD = 100.0, 20.0
"""Posture gains of the tests: ω_n = 10 rad/s, ζ = 1 on the null-space acceleration."""


@pytest.fixture(scope="module")
def generated(systems, tmp_path_factory):
    """Each system's generated folder (double precision, default options)."""
    from generator.codegen.emit import generate_system

    root = tmp_path_factory.mktemp("generated")
    return {name: generate_system(s, root / name).out_dir for name, s in systems.items()}


def _controllers(folder, home):
    """(term on, term off): two runtimes of one folder, saturation out of the way (tau_max
    1e6), the posture term on in the first."""
    from generator.codegen.runtime_binding import Controller

    on, off = Controller(folder), Controller(folder)
    for c in (on, off):
        # the algebra is under test, not the limits: random states may exceed the Panda's
        # rated joint speeds (2.175 rad/s, now the runtime's default qd_max)
        c.tau_max = 1e6
        c.qd_max = 1e3
    on.ns_home, on.ns_kp, on.ns_kd = home, NS_KP, NS_KD
    on.check()
    off.check()
    return on, off


@needs_gcc
@pytest.mark.parametrize("name", ["dual_panda_rod", "ur5_panda_plate"])
def test_posture_term_has_no_task_space_effect(systems, generated, name):
    """With the term on, the torque's change τ_ns = τ_on − τ_off is a pure self-motion, checked
    with Pinocchio alone: J_i D_i⁻¹ τ_ns,i = 0 for every arm (Pinocchio's hand Jacobian and
    joint-space inertia); τ_ns = 0 exactly on the six-joint UR5; and Pinocchio's closed chain
    under τ_on and τ_off has the same object acceleration and hand wrenches, its joint
    accelerations differing by (I − J_i⁺ J_i) σ_i, σ = −K_ns (θ − θ_home) − D_ns θ̇.

    Tolerances, from the conditioning of the two computations: the runtime projects with
    J_i⁺ J_i from a Cholesky factor of J_i J_iᵀ (rounding ~cond(J_i)² ε of |σ_i|) and
    multiplies by D_i; Pinocchio applies D_i⁻¹ (~cond(D_i) ε). So |J_i D_i⁻¹ τ_ns,i| and
    the θ̈ difference must be within 10 (cond(J_i)² + cond(D_i)) ε of |σ_i| (2e-13 to 3e-13
    here; the errors found are 2e-16 to 6e-15); the closed chain's ṡ_a and wrenches, a solve
    with its own conditioning, within 1e-9 relative (the tolerance of
    tests/test_closed_chain.py; 6e-14 found), while |τ_ns| is 0.6 … 1.3 N m."""
    system = systems[name]
    home = np.concatenate([m.home for m in system.arms])
    on, off = _controllers(generated[name], home)
    model, chain = SymbolicSystem(system), ClosedChain(system)
    rng = np.random.default_rng(17)
    zeros = np.zeros(6 * system.r)
    for _ in range(4):
        state = random_state(system, rng, null_speed=0.5)
        z = np.asarray(model.z(state.q)[0]).ravel() + 0.01
        out_on, out_off = (
            c.step(state.q, state.qd, zeros, z, zeros, zeros, zeros) for c in (on, off)
        )
        assert out_on["rc"] == 0 and out_off["rc"] == 0, (out_on["fault"], out_off["fault"])
        np.testing.assert_array_equal(out_on["tau_f"], out_off["tau_f"])
        tau_ns = out_on["tau"] - out_off["tau"]
        sigma = -NS_KP * (state.q - home) - NS_KD * state.qd
        pin_on = chain.forward_dynamics(state.q, state.qd, out_on["tau"])
        pin_off = chain.forward_dynamics(state.q, state.qd, out_off["tau"])
        for i, (mount, s) in enumerate(zip(system.arms, system.slices, strict=True)):
            ref = ArmReference(mount.arm)
            jac, mass = ref.jacobian(state.q[s]), ref.mass_matrix(state.q[s])
            if mount.arm.n == 6:
                assert np.all(tau_ns[s] == 0.0), f"{name}: six-joint arm {i} got a null torque"
                continue
            tol = 10 * (np.linalg.cond(jac) ** 2 + np.linalg.cond(mass)) * EPS
            scale = np.abs(sigma[s]).max()
            assert np.abs(tau_ns[s]).max() > 0.1  # the term does something
            assert np.abs(jac @ np.linalg.solve(mass, tau_ns[s])).max() <= tol * scale
            null = np.eye(mount.arm.n) - np.linalg.pinv(jac) @ jac
            dqdd = pin_on.qdd[s] - pin_off.qdd[s]
            assert np.abs(dqdd - null @ sigma[s]).max() <= tol * scale
        for a, b in (
            (pin_on.sdot_a, pin_off.sdot_a),
            (pin_on.hand_wrenches, pin_off.hand_wrenches),
        ):
            assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


@needs_gcc
def test_posture_term_keeps_the_panda_pair_near_home_in_closed_loop(systems, generated):
    """Two seconds of track on dual_panda_rod (rest, then the 10 cm line) in closed loop with
    the C runtime on the ideal Pinocchio plant (closed_loop.IDEAL_GAINS). The posture error the
    term can act on is each arm's null-space part |(I − J_i⁺ J_i)(θ_i − θ_home,i)| (Pinocchio's
    Jacobian). With the term off the self-motion drifts (0.037 rad at 2 s; the law's τ_m
    assumes a zero null-space acceleration that the dynamics does not keep); with
    K_ns = 100 s⁻², D_ns = 20 s⁻¹ it ends at 0.0024 rad. The object's tracking stays as it
    was: the term leaves the object's continuous-time dynamics exactly alone (the test above);
    what couples it to the task in a sampled loop is the torque held for 7 ms while the arms
    move, second order in the period, so the RMS position error (1.27 µm) may change by 1 % of
    itself at most (2.9 nm, 0.23 %, found)."""
    from generator.simulation.control.runtime_controller import IDEAL_GAINS, RuntimeController
    from generator.simulation.experiments.harness import run
    from generator.simulation.experiments.scenarios import Scenario

    system = systems["dual_panda_rod"]
    home = np.concatenate([m.home for m in system.arms])
    refs = [ArmReference(m.arm) for m in system.arms]

    def null_posture_error(theta):
        worst = 0.0
        for ref, s in zip(refs, system.slices, strict=True):
            jac = ref.jacobian(theta[s])
            null = np.eye(jac.shape[1]) - np.linalg.pinv(jac) @ jac
            worst = worse(worst, float(np.linalg.norm(null @ (theta[s] - home[s]))))
        return worst

    results = {}
    for kp, kd in ((0.0, 0.0), (NS_KP, NS_KD)):
        scenario = Scenario(system, "track")
        ctrl = RuntimeController(scenario, IDEAL_GAINS["track"], generated=generated[system.name])
        ctrl.ctrl.ns_home, ctrl.ctrl.ns_kp, ctrl.ctrl.ns_kd = home, kp, kd
        ctrl.ctrl.check()
        res = run(system, scenario, ctrl, duration=2.0)
        assert ctrl.faults == 0
        tracking = np.sqrt(np.mean(np.sum((res["p_a"] - res["z_d"][:, :3]) ** 2, axis=1)))
        results[kp > 0] = (null_posture_error(res["theta"][-1]), tracking)
    (drift_off, track_off), (drift_on, track_on) = results[False], results[True]
    assert drift_off > 0.02, f"no drift to remove: {drift_off:.3g} rad"
    assert drift_on < 0.1 * drift_off, f"on {drift_on:.3g} rad, off {drift_off:.3g} rad"
    assert abs(track_on - track_off) <= 1e-2 * track_off
