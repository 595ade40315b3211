"""The closed-chain oracle (generator.reference.closed_chain) checked against physics, not the
symbolic model.

Every check below uses only Pinocchio quantities and elementary rigid-body relations:
- the rigid grasp is honoured: each hand's classical acceleration is what the object's motion
  implies, a_h = a_a + α × (O_h − O_a) + ω × (ω × (O_h − O_a)), α_h = α_a;
- the object's Newton–Euler equation holds with the hand wrenches f_hi and f_e;
- f_hi from each six-joint arm's own dynamics (crba, nonLinearEffects, hand Jacobian) equals the
  one converted from Pinocchio's constraint forces; for redundant arms the converted one satisfies
  the arm's equation D θ̈ + E = τ − Jᵀ f_h;
- consistent states close (all arms imply one object pose) and their velocities agree.

Tolerances: quantities are double precision results of O(1e2..1e3) operations on values of
order 1..1e3 (accelerations under random torques, wrenches of tens of N), so rounding is
~1e-13 of their magnitude; every comparison uses 1e-9 relative to the magnitude of the compared
quantity (floor 1), leaving that margin while any wrong term (a sign, a missing ω × v, a wrench
referred to the wrong point) shows at >= 1e-3. The arm-dynamics inversion multiplies rounding
by cond(J_i) (at most a few tens at the sampled configurations), so that comparison uses
1e-9 · cond(J_i). IK states close to 1e-10 (the Newton iteration stops at a 1e-12 log-map error).
"""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from generator.description.arm import load_arm
from generator.description.system import ArmMount, load_system
from generator.reference import ArmReference
from generator.reference.closed_chain import (
    ClosedChain,
    InverseKinematicsError,
    home_object_pose,
    place_bases,
    random_state,
    state_from_object,
    wrench_at,
)

from helpers import pose_rpy

TOL = 1e-9
CLOSE_TOL = 1e-10
SAMPLES = 12


def _random_q(arm, rng, margin=0.2):
    lo, hi = arm.lower, arm.upper
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    span = hi - lo
    return rng.uniform(lo + margin * span, hi - margin * span)


def _well_conditioned_q(system, rng, min_singular=0.15):
    """Random configurations whose hand Jacobians all have singular values > min_singular:
    away from singularities, and (the PUMA's elbow) far enough inside the workspace that the
    ±5 cm / ±10° object displacements of random_state stay reachable (with 0.05 about a third
    of the displaced poses were out of reach)."""
    while True:
        qs = [_random_q(m.arm, rng) for m in system.arms]
        if all(
            np.linalg.svd(ArmReference(m.arm).jacobian(q), compute_uv=False)[-1] > min_singular
            for m, q in zip(system.arms, qs, strict=True)
        ):
            return qs


def _with_arms(system, mounts, name):
    s_i = np.zeros(6 * (len(mounts) - 1))
    return dataclasses.replace(system, arms=tuple(mounts), s_i=s_i, name=name)


def _triple_puma(rng):
    """Three PUMA 560 on the rod: the two of the preset plus one holding its middle from
    above, bases placed for random well-conditioned configurations."""
    dual = load_system("dual_puma560_rod")
    puma = dual.arms[0].arm
    third = ArmMount(
        arm=puma, base=np.eye(4), grasp=pose_rpy([180, 0, 30], [0.0, 0.05, 0.25]), home=np.zeros(6)
    )  # base and home are set by place_bases
    system = _with_arms(dual, dual.arms + (third,), "triple_puma560_rod")
    return place_bases(system, _well_conditioned_q(system, rng))


def _puma_panda(rng):
    """A PUMA 560 and a (redundant) Panda holding the rod, bases placed at random
    configurations."""
    dual = load_system("dual_puma560_rod")
    panda = load_arm("panda")
    mount = ArmMount(
        arm=panda, base=np.eye(4), grasp=pose_rpy([0, 90, 0], [0.0, 0.0, 0.4]), home=np.zeros(7)
    )
    system = _with_arms(dual, (dual.arms[0], mount), "puma_panda_rod")
    return place_bases(system, _well_conditioned_q(system, rng))


def _systems():
    rng = np.random.default_rng(7)
    return {
        "dual_puma560_rod": load_system("dual_puma560_rod"),
        "triple_puma560": _triple_puma(rng),
        "puma_panda": _puma_panda(rng),
    }


SYSTEMS = _systems()


def _close(a, b, tol=TOL):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(a - b)))
    assert err <= tol * scale, f"error {err:.3g} > {tol:.1g} x {scale:.3g}"
    return err / scale


def _torques(chain, state, rng):
    """Gravity-and-bias compensating torques plus random ones of a few N m: accelerations of
    order 1..1e2 instead of the 1e4 that raw random torques give on the light wrists."""
    q, v, _, _ = chain.full_state(state.q, state.qd)
    nle = pin.nonLinearEffects(chain.model, chain.model.createData(), q, v)[: chain.n]
    return nle + rng.uniform(-5.0, 5.0, chain.n)


def _cases(name, rng, f_e=True, null_speed=0.0):
    system = SYSTEMS[name]
    chain = ClosedChain(system)
    for k in range(SAMPLES):
        state = random_state(system, rng, null_speed=null_speed)
        fe = rng.uniform(-20.0, 20.0, 6) if (f_e and k % 2) else None
        yield chain, state, _torques(chain, state, rng), fe


@pytest.fixture(params=list(SYSTEMS))
def name(request):
    return request.param


# --------------------------------------------------------------------------------------------


def test_states_close_and_match_request(name):
    rng = np.random.default_rng(11)
    system = SYSTEMS[name]
    chain = ClosedChain(system)
    for _ in range(SAMPLES):
        st = random_state(system, rng, null_speed=0.5)
        for i in range(system.r):
            T = chain.object_pose(st.q, i)
            assert np.max(np.abs(T - st.T_a)) < CLOSE_TOL
        for q, m in zip(system.split(st.q), system.arms, strict=True):
            assert np.all(q >= m.arm.lower) and np.all(q <= m.arm.upper)


def test_velocities_consistent(name):
    """Every hand moves as the rigid grasp implies, and full_state's object twist is s_a."""
    rng = np.random.default_rng(12)
    system = SYSTEMS[name]
    chain = ClosedChain(system)
    for _ in range(SAMPLES):
        st = random_state(system, rng, null_speed=0.5)
        q, v, T_a, s_a = chain.full_state(st.q, st.qd)
        _close(s_a, st.s_a)
        data = chain.model.createData()
        pin.forwardKinematics(chain.model, data, q, v)
        pin.updateFramePlacements(chain.model, data)
        w = s_a[3:]
        for i in range(system.r):
            o_h = data.oMf[chain.hand_frames[i]].translation
            s_h = pin.getFrameVelocity(
                chain.model, data, chain.hand_frames[i], pin.LOCAL_WORLD_ALIGNED
            ).vector
            expected = np.concatenate([s_a[:3] + np.cross(w, o_h - T_a[:3, 3]), w])
            _close(s_h, expected)
            _close(chain.hand_jacobian(st.q, i) @ st.qd[chain.arm_v[i]], expected)
        # The free-flyer's own (body) velocity, seen world-aligned at O_a, is s_a too.
        obj = chain.model.getFrameId("object")
        _close(pin.getFrameVelocity(chain.model, data, obj, pin.LOCAL_WORLD_ALIGNED).vector, s_a)


def test_null_speed_moves_redundant_arm_only_in_null_space():
    system = SYSTEMS["puma_panda"]
    rng = np.random.default_rng(13)
    T = home_object_pose(system)
    s_a = np.array([0.1, -0.2, 0.05, 0.3, 0.1, -0.4])
    a = state_from_object(system, T, s_a)
    b = state_from_object(system, T, s_a, rng=rng, null_speed=0.7)
    _close(a.q, b.q)
    sl = slice(6, 13)
    assert abs(np.linalg.norm(b.qd[sl] - a.qd[sl]) - 0.7) < 1e-12
    _close(b.qd[:6], a.qd[:6])
    J = ClosedChain(system).hand_jacobian(b.q, 1)
    _close(J @ (b.qd[sl] - a.qd[sl]), np.zeros(6))


def test_constraint_honoured(name):
    """Hand classical accelerations (Pinocchio, from the solved a) equal those the object's
    motion implies; ṡ_a agrees with Pinocchio's classical acceleration of the object frame."""
    rng = np.random.default_rng(21)
    for chain, st, tau, fe in _cases(name, rng, null_speed=0.5):
        res = chain.forward_dynamics(st.q, st.qd, tau, fe)
        data = chain.model.createData()
        pin.forwardKinematics(chain.model, data, res.q, res.v, res.a)
        pin.updateFramePlacements(chain.model, data)
        obj = chain.model.getFrameId("object")
        _close(
            pin.getFrameClassicalAcceleration(
                chain.model, data, obj, pin.LOCAL_WORLD_ALIGNED
            ).vector,
            res.sdot_a,
        )
        a_a, al, w = res.a_a, res.alpha_a, res.s_a[3:]
        for i in range(chain.r):
            d = res.hand_origins[i] - res.T_a[:3, 3]
            got = pin.getFrameClassicalAcceleration(
                chain.model, data, chain.hand_frames[i], pin.LOCAL_WORLD_ALIGNED
            ).vector
            expected = np.concatenate([a_a + np.cross(al, d) + np.cross(w, np.cross(w, d)), al])
            _close(got, expected)


def test_object_newton_euler(name):
    """Σ_i f_hi referred to O_a, minus f_e referred to O_a, equals M_a ṡ_a + N_a."""
    rng = np.random.default_rng(22)
    system = SYSTEMS[name]
    m, I_body, g = system.object.mass, system.object.inertia, system.gravity
    for chain, st, tau, fe in _cases(name, rng, null_speed=0.5):
        res = chain.forward_dynamics(st.q, st.qd, tau, fe)
        R, o_a = res.T_a[:3, :3], res.T_a[:3, 3]
        I_a = R @ I_body @ R.T
        w = res.s_a[3:]
        f_a = sum(wrench_at(res.hand_wrenches[i], res.hand_origins[i], o_a) for i in range(chain.r))
        if fe is not None:
            o_e = o_a + R @ system.contact.point
            f_a = f_a - wrench_at(fe, o_e, o_a)
        lhs = np.concatenate([m * res.a_a - m * g, I_a @ res.alpha_a + np.cross(w, I_a @ w)])
        _close(f_a, lhs)


def test_arm_dynamics_wrench_equals_constraint_wrench(name):
    """Six-joint arms: f_hi solved from the arm's own dynamics equals the converted constraint
    force. Every arm (also redundant ones): the converted constraint force satisfies
    D_i θ̈_i + E_i = τ_i − J_iᵀ f_hi with Pinocchio's crba and nonLinearEffects."""
    rng = np.random.default_rng(23)
    for chain, st, tau, fe in _cases(name, rng, null_speed=0.5):
        res = chain.forward_dynamics(st.q, st.qd, tau, fe)
        data = chain.model.createData()
        M = pin.crba(chain.model, data, res.q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(chain.model, data, res.q, res.v)
        for i, mount in enumerate(chain.system.arms):
            sv = chain.arm_v[i]
            J = chain.hand_jacobian(st.q, i)
            lhs = M[sv, sv] @ res.qdd[sv] + nle[sv]
            _close(lhs, tau[sv] - J.T @ res.constraint_wrenches[i])
            if mount.arm.n == 6:
                assert res.from_arm_dynamics[i]
                _close(res.hand_wrenches[i], res.constraint_wrenches[i], TOL * np.linalg.cond(J))
            else:
                assert not res.from_arm_dynamics[i]
                assert np.array_equal(res.hand_wrenches[i], res.constraint_wrenches[i])


def test_rest_supported_by_environment():
    """A known answer fixing the signs of f_e: at rest at home, with every arm's torque equal to
    its own gravity torque and the environment pushing the object up with m g through O_a
    (f_e = m g: the object pushes on the environment along gravity; O_e is straight below O_a),
    nothing accelerates and the hands carry nothing."""
    system = SYSTEMS["dual_puma560_rod"]
    chain = ClosedChain(system)
    st = state_from_object(system, home_object_pose(system), np.zeros(6))
    q, v, _, _ = chain.full_state(st.q, st.qd)
    grav = pin.computeGeneralizedGravity(chain.model, chain.model.createData(), q)[: chain.n]
    m = system.object.mass
    fe = np.concatenate([m * system.gravity, np.zeros(3)])
    res = chain.forward_dynamics(st.q, st.qd, grav, fe)
    _close(res.qdd, np.zeros(chain.n))
    _close(res.sdot_a, np.zeros(6))
    _close(res.hand_wrenches, np.zeros((2, 6)))


def test_rotors_flag():
    system = SYSTEMS["dual_puma560_rod"]
    bare = ClosedChain(system, rotors=False)
    assert not np.any(bare.model.armature)
    full = ClosedChain(system)
    assert np.all(full.model.armature[: full.n] > 0)
    rng = np.random.default_rng(31)
    st = random_state(system, rng)
    tau = _torques(bare, st, rng)
    a, b = bare.forward_dynamics(st.q, st.qd, tau), full.forward_dynamics(st.q, st.qd, tau)
    _close(a.hand_wrenches, a.constraint_wrenches, 1e-7)
    assert np.max(np.abs(a.qdd - b.qdd)) > 1e-3


def test_place_bases_closes_anywhere():
    rng = np.random.default_rng(41)
    system = SYSTEMS["triple_puma560"]
    for _ in range(5):
        qs = [_random_q(m.arm, rng, 0.0) for m in system.arms]
        placed = place_bases(system, qs)
        chain = ClosedChain(placed)
        T0 = chain.object_pose(np.concatenate(qs), 0)
        for i in range(placed.r):
            assert np.max(np.abs(chain.object_pose(np.concatenate(qs), i) - T0)) < CLOSE_TOL
        _close(placed.home, np.concatenate(qs))


def test_short_arm_rejected():
    dual = SYSTEMS["dual_puma560_rod"]
    puma = dual.arms[0].arm
    five = dataclasses.replace(puma, joints=puma.joints[:5])
    mount = dataclasses.replace(dual.arms[1], arm=five, home=np.zeros(5))
    with pytest.raises(ValueError):
        ClosedChain(_with_arms(dual, (dual.arms[0], mount), "short"))


def test_ik_failure_raises():
    system = SYSTEMS["dual_puma560_rod"]
    T = home_object_pose(system)
    T[:3, 3] += [0.0, 0.0, 5.0]  # far out of reach
    with pytest.raises(InverseKinematicsError):
        state_from_object(system, T, np.zeros(6))


def test_accepts_per_arm_lists():
    system = SYSTEMS["dual_puma560_rod"]
    chain = ClosedChain(system)
    st = random_state(system, np.random.default_rng(51))
    tau = np.linspace(-3, 3, chain.n)
    a = chain.forward_dynamics(st.q, st.qd, tau)
    split = lambda x: np.split(x, [6])  # noqa: E731
    b = chain.forward_dynamics(split(st.q), split(st.qd), split(tau))
    assert np.array_equal(a.qdd, b.qdd)
    with pytest.raises(ValueError):
        chain.forward_dynamics(st.q[:-1], st.qd, tau)


def test_welded_object_is_the_free_flyer(name):
    """The object as a body of arm 0's last link, the other hands tied to it (``welded``), gives
    Pinocchio's free-flyer answer: θ̈, ṡ_a and every hand wrench (hand 0's from the object's
    Newton-Euler equation) to TOL, with and without f_e."""
    rng = np.random.default_rng(17)
    welded = ClosedChain(SYSTEMS[name], welded=True)
    for chain, state, tau, fe in _cases(name, rng):
        ff = chain.forward_dynamics(state.q, state.qd, tau, fe)
        we = welded.forward_dynamics(state.q, state.qd, tau, fe)
        _close(we.qdd, ff.qdd)
        _close(we.sdot_a, ff.sdot_a)
        _close(we.constraint_wrenches, ff.constraint_wrenches)
        _close(we.hand_wrenches, ff.hand_wrenches)


def test_a_light_object_gets_the_welded_reference(tmp_path):
    """A 1 g bead of 4e-13 kg m² (issue 27: ``check`` failed it at 1.1e-3): the free-flyer's
    mass matrix (condition near 1e13) loses the reference's digits, the welded one keeps them,
    so ``check`` picks it, says so, and the model passes at its tolerances. The paper's rod keeps
    the free-flyer."""
    from pathlib import Path

    from generator.reference.check import WELDED, check_system, passed, reference_chain

    text = (
        Path(__file__).parents[1] / "generator" / "presets" / "systems" / "dual_puma560_rod.toml"
    ).read_text()
    text = text.replace("mass = 1.5", "mass = 0.001", 1)
    text = text.replace("inertia = [7.5e-5, 0.18, 0.18]", "inertia = [4e-13, 4e-13, 4e-13]", 1)
    (tmp_path / "bead.toml").write_text(text.replace('name = "dual_puma560_rod"', 'name = "bead"'))
    bead = load_system(tmp_path / "bead.toml")
    assert bead.object.mass == 0.001
    rng = np.random.default_rng(3)
    state = random_state(bead, rng)
    tau = rng.normal(scale=10.0, size=bead.n)
    ff = ClosedChain(bead).forward_dynamics(state.q, state.qd, tau)
    we = ClosedChain(bead, welded=True).forward_dynamics(state.q, state.qd, tau)
    assert np.abs(ff.sdot_a - we.sdot_a).max() > 1e-6  # the digits the free-flyer loses
    assert reference_chain(bead, True).welded
    assert not reference_chain(SYSTEMS["dual_puma560_rod"], True).welded
    errors = check_system(bead, samples=3)
    assert errors.reference == WELDED and passed(errors), dict(errors)
