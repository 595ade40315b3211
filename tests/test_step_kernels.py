"""The control step's per-arm kernels (``ArmType.step_measure`` / ``step_torque`` /
``step_torque_dls``) against Pinocchio, arm by arm, for each path through them: the PUMA 560
(spherical wrist at the hand origin), the PUMA 560 with a tool offset (spherical wrist away from
the hand: the offset stick d), a PUMA 560 whose wrist axes do not meet (dense 6 x 6 solve) and
the Panda (seven joints: pseudo-inverse and null-space term).

The reference is built here from Pinocchio's frame Jacobian, classical acceleration, ``crba``
and ``nonLinearEffects`` with numpy's pseudo-inverse, following
docs/model.md#control-step-measure-and-control term by term
(J_bi = D(l)^-T J_i, b_i the tip bias, P_i = J_i^+ D(l)^T); the kernels never form J_bi, P_i or
J_i^+ and solve by blocks. Tolerance 1e-10 relative to the torque scale: double rounding of a
few thousand operations is ~1e-13; any wrong term is O(1).
"""

import dataclasses

import numpy as np
import pytest

from generator.description.arm import load_arm
from generator.description.system import load_system
from generator.model.symbolic_arm import ArmModelOptions, SymbolicArm, wrist_centre
from generator.model.symbolic_system import (
    ArmType,
    SymbolicSystem,
    SystemModelOptions,
    geometry_vector,
)
from generator.reference import ArmReference
from generator.reference.closed_chain import random_state

TOL = 1e-10
GRAVITY = np.array([0.3, -0.2, -9.81])


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _stick(l):
    return np.block([[np.eye(3), np.zeros((3, 3))], [-_skew(l), np.eye(3)]])


def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _variants():
    puma = load_arm("puma560")
    tool = np.eye(4)
    tool[:3, 3] = [0.02, -0.01, 0.08]
    joints = list(puma.joints)
    moved = joints[4].placement.copy()
    moved[:3, 3] += [0.03, 0.0, 0.01]  # joint 5 off the wrist point
    joints[4] = dataclasses.replace(joints[4], placement=moved)
    return {
        "puma560": puma,
        "puma560_tool": dataclasses.replace(puma, tool=tool),
        "puma560_offset_wrist": dataclasses.replace(puma, joints=tuple(joints)),
        "panda": load_arm("panda"),
    }


VARIANTS = _variants()


def test_wrist_centre_detection():
    """Which variants have a spherical wrist, and where (hand frame)."""
    centres = {k: wrist_centre(SymbolicArm(a)) for k, a in VARIANTS.items()}
    np.testing.assert_array_equal(centres["puma560"], np.zeros(3))
    np.testing.assert_allclose(centres["puma560_tool"], [-0.02, 0.01, -0.08], atol=1e-12)
    assert centres["puma560_offset_wrist"] is None and centres["panda"] is None


def _world_terms(ref, q, qd, base, grasp):
    """Pinocchio's hand pose, Jacobian, tip bias and stick in Σ0 for an arm at ``base``."""
    rb = base[:3, :3]
    t_h = ref.fk(q)
    r_h, p_h = rb @ t_h[:3, :3], rb @ t_h[:3, 3] + base[:3, 3]
    blk = np.kron(np.eye(2), rb)
    j_h = blk @ ref.jacobian(q)
    acc = blk @ ref.Jdot_qdot(q, qd)
    l = r_h @ grasp[:3, 3]
    w = j_h[3:] @ qd
    b = np.concatenate([acc[:3] + np.cross(acc[3:], l) + np.cross(w, np.cross(w, l)), acc[3:]])
    return r_h, p_h, j_h, l, b


def _old_formula(d_m, e_m, j_h, l, b, w_p, y_f, m_x, n_r, sig, lam, damped):
    """Law (7)'s per-arm rows as products of the matrices (the step before issue 15):
    (τ_p, τ_f, τ_m) = (D P w_p + J_bᵀ m_x, J_bᵀ y_f, E − D P b + D (I − J⁺J) σ + J_bᵀ n_r)."""
    n = j_h.shape[1]
    j_b = np.linalg.inv(_stick(l)).T @ j_h
    if damped:
        jp = j_h.T @ np.linalg.inv(j_h @ j_h.T + lam**2 * np.eye(6))
    else:
        jp = np.linalg.pinv(j_h)
    p = jp @ _stick(l).T
    tau_p = d_m @ p @ w_p + j_b.T @ m_x
    tau_m = e_m - d_m @ p @ b + j_b.T @ n_r
    if n > 6:
        tau_m = tau_m + d_m @ (np.eye(n) - jp @ j_h) @ sig
    return tau_p, j_b.T @ y_f, tau_m


def _check_torques(at, meas_terms, d_m, e_m, j_h, l, b, rng):
    """``step_torque`` and ``step_torque_dls`` at random object-level inputs give τ_pm =
    τ_p + τ_m and τ_f of the old formula."""
    n = j_h.shape[1]
    w_p, y_f, m_x, n_r = (rng.normal(size=6) for _ in range(4))
    sig, lam = rng.normal(size=n), 0.05
    for damped in (False, True):
        tau_p, tau_f, tau_m = _old_formula(
            d_m, e_m, j_h, l, b, w_p, y_f, m_x, n_r, sig, lam, damped
        )
        args = (meas_terms, sig, w_p, y_f, m_x, n_r)
        got = at.step_torque_dls(*args, lam) if damped else at.step_torque(*args)
        scale = max(1.0, np.abs(tau_m).max(), np.abs(tau_p).max())
        for g, want in zip(got, (tau_p + tau_m, tau_f), strict=True):
            np.testing.assert_allclose(np.array(g).ravel(), want, rtol=0, atol=TOL * scale)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_step_kernels_match_pinocchio(name):
    arm = VARIANTS[name]
    at = ArmType(SymbolicArm(arm, ArmModelOptions(gravity=tuple(GRAVITY))), "t")
    assert at.spherical_wrist == (name in ("puma560", "puma560_tool"))
    ref = ArmReference(arm, GRAVITY)
    rng = np.random.default_rng(3)
    n = arm.n
    for _ in range(20):
        q = rng.uniform(np.maximum(arm.lower, -np.pi), np.minimum(arm.upper, np.pi))
        qd = rng.normal(size=n)
        base = np.eye(4)
        base[:3, :3], base[:3, 3] = _rotation(rng), rng.normal(size=3)
        grasp = np.eye(4)
        grasp[:3, :3], grasp[:3, 3] = _rotation(rng), rng.normal(scale=0.3, size=3)
        f_h = rng.normal(size=6)
        geom = geometry_vector(base, grasp)
        r_h, p_h, j_h, l, b = _world_terms(ref, q, qd, base, grasp)
        j_b = np.linalg.inv(_stick(l)).T @ j_h
        meas = at.step_measure(q, qd, geom, f_h)
        _check_torques(at, meas[5], ref.mass_matrix(q), ref.bias(q, qd), j_h, l, b, rng)
        f_w = np.concatenate([r_h @ f_h[:3], r_h @ f_h[3:]])
        want_meas = (
            p_h + l,
            r_h @ grasp[:3, :3],
            j_b @ qd,
            _stick(l) @ f_w,
            np.sqrt(np.linalg.det(j_h @ j_h.T)),
        )
        for g, want in zip(meas[:5], want_meas, strict=True):
            np.testing.assert_allclose(
                np.array(g).reshape(np.shape(want)),
                want,
                rtol=TOL,
                atol=TOL * max(1.0, np.abs(want).max()),
            )


@pytest.mark.parametrize("name", ["dual_puma560_rod", "dual_panda_rod"])
def test_step_torques_at_closed_chain_states(name):
    """Every arm's step at closed-chain consistent states (Pinocchio's inverse kinematics of a
    displaced, moving object) with exact friction: τ_pm and τ_f of the per-arm inverse dynamics
    equal the old formula from Pinocchio's crba, nonLinearEffects (+ the description's
    friction) and frame Jacobians."""
    system = load_system(name)
    model = SymbolicSystem(system, SystemModelOptions(friction="exact"))
    rng = np.random.default_rng(11)
    for _ in range(5):
        state = random_state(system, rng, null_speed=0.3)
        for i, (mount, s) in enumerate(zip(system.arms, system.slices, strict=True)):
            at, q, qd = model.arm_type[i], state.q[s], state.qd[s]
            ref = ArmReference(mount.arm, system.base_gravity(i))
            _, _, j_h, l, b = _world_terms(ref, q, qd, mount.base, mount.grasp)
            meas = at.step_measure(q, qd, geometry_vector(mount.base, mount.grasp), np.zeros(6))
            e_m = ref.bias(q, qd, "exact")
            _check_torques(at, meas[5], ref.mass_matrix(q), e_m, j_h, l, b, rng)
