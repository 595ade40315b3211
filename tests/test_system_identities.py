"""Identities of the grasp matrices, kinematics by finite differences, statics (5) against
Pinocchio's frame Jacobians, and the r = 1 reduction to a single arm carrying a payload.

Tolerances: identities of exact rationals are checked exactly in SymPy; float results at 1e-10
relative (double rounding of a few thousand operations, far below any wrong term); finite
differences at 1e-6 (central differences with step 1e-6 have truncation error ~1e-12 times the
third derivative and rounding ~1e-10 / 1e-6, so 1e-6 bounds both).
"""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

from generator.description.system import load_system
from generator.model import grasp_matrices as gm
from generator.model.symbolic_system import SymbolicSystem
from generator.reference import ArmReference, add_arm
from generator.reference.closed_chain import random_state

TOL = 1e-10


@pytest.mark.parametrize("r", [1, 2, 3, 4, 8])
def test_grasp_matrix_identities_exact(r):
    u, u_inv, w, v = gm.U(r), gm.U_inv(r), gm.W(r), gm.V(r)
    assert u_inv * u == sp.eye(6 * r)
    assert u * u_inv == sp.eye(6 * r)
    if r > 1:
        assert w * v == sp.zeros(6, 6 * (r - 1))
    assert w * gm.W_pinv(r) == sp.eye(6)


@pytest.mark.parametrize("r", [2, 3, 4])
def test_power_duality(r):
    """q_bᵀ w_b = f_aᵀ s_a + f_rᵀ s_r with q_b = U [f_a; f_r], [s_a; s_r] = Uᵀ w_b."""
    rng = np.random.default_rng(r)
    u = gm.numeric(gm.U(r))
    f = rng.normal(size=6 * r)
    w_b = rng.normal(size=6 * r)
    q_b = u @ f
    s = u.T @ w_b
    assert abs(q_b @ w_b - f @ s) <= TOL * np.abs(q_b).max() * np.abs(w_b).max() * 6 * r


@pytest.fixture(scope="module")
def dual():
    system = load_system("dual_puma560_rod")
    return system, SymbolicSystem(system)


def _perturbed(system, rng, scale=0.2):
    return system.home + rng.uniform(-scale, scale, system.n)


def _hand_jacobians(system, th):
    """Per arm, from Pinocchio (``ArmReference``): the stick l_i from the hand origin to O_a and
    the hand Jacobian J_i, both in world axes."""
    out = []
    for i, (mount, q) in enumerate(zip(system.arms, system.split(th), strict=True)):
        ref = ArmReference(mount.arm, system.base_gravity(i))
        rb = mount.base[:3, :3]
        l = rb @ ref.fk(q)[:3, :3] @ mount.grasp[:3, 3]
        j = ref.jacobian(q)
        out.append((l, np.vstack([rb @ j[:3], rb @ j[3:]])))
    return out


@pytest.mark.parametrize("name", ["dual_puma560_rod", "triple_puma560_plate", "dual_panda_rod"])
def test_u_is_J_theta_dot_and_J_matches_finite_differences_of_z(name):
    """At consistent states (the object orientation is one rotation, seen by every arm)."""
    system = load_system(name)
    model = SymbolicSystem(system)
    rng = np.random.default_rng(4)
    for _ in range(5):
        state = random_state(system, rng, null_speed=0.3)
        th, dth = state.q, state.qd
        jac = np.array(model.J(th))
        np.testing.assert_allclose(np.array(model.u(th, dth)).ravel(), jac @ dth, atol=TOL)
        eps = 1e-6
        zp = [np.array(x) for x in model.z(th + eps * dth)]
        zm = [np.array(x) for x in model.z(th - eps * dth)]
        z0 = [np.array(x) for x in model.z(th)]
        u = jac @ dth
        # position of the object and internal position differences: plain derivatives
        np.testing.assert_allclose((zp[2] - zm[2]).ravel() / (2 * eps), u[:3], atol=1e-6)
        for j in range(system.r - 1):
            dz = (zp[0] - zm[0]).ravel()[6 + 6 * j : 9 + 6 * j] / (2 * eps)
            np.testing.assert_allclose(dz, u[6 + 6 * j : 9 + 6 * j], atol=1e-6)
        # object angular velocity: Ṙ_a R_aᵀ = [ω_a]×
        wdot = (zp[1] - zm[1]) / (2 * eps) @ z0[1].T
        np.testing.assert_allclose([wdot[2, 1], wdot[0, 2], wdot[1, 0]], u[3:6], atol=1e-6)


def test_statics_against_pinocchio_frame_jacobians(dual):
    """(5): Jᵀ [f_a; f_r] = Σ J_iᵀ f_hi, f_hi = D_bi⁻¹ f_bi, q_b = U [f_a; f_r]."""
    system, model = dual
    rng = np.random.default_rng(5)
    u = gm.numeric(gm.U(system.r))
    for _ in range(20):
        th = _perturbed(system, rng)
        f = rng.normal(size=6 * system.r)
        q_b = u @ f
        tau = []
        for i, (l, j_world) in enumerate(_hand_jacobians(system, th)):
            f_b = q_b[6 * i : 6 * i + 6]
            f_h = np.concatenate([f_b[:3], f_b[3:] + np.cross(l, f_b[:3])])  # D_bi⁻¹ f_bi
            tau.append(j_world.T @ f_h)
        ours = np.array(model.J(th)).T @ f
        np.testing.assert_allclose(
            ours, np.concatenate(tau), rtol=0, atol=TOL * max(1, np.abs(ours).max())
        )


def test_jpinv_is_inverse_and_dls_tends_to_it(dual):
    system, model = dual
    th = system.home + 0.1
    jac, jp = np.array(model.J(th)), np.array(model.Jpinv(th))
    np.testing.assert_allclose(jp @ jac, np.eye(system.n), atol=1e-9)
    np.testing.assert_allclose(np.array(model.Jpinv_dls(th, 0.0)), jp, atol=1e-9)
    damped = np.array(model.Jpinv_dls(th, 0.1))
    assert np.abs(damped - jp).max() > 1e-3  # damping changes it ...
    assert np.isfinite(damped).all()


@pytest.mark.parametrize("name", ["dual_puma560_rod", "triple_puma560_plate", "dual_panda_rod"])
def test_velocity_from_the_step_terms_is_the_per_arm_inverse(name):
    """``velocity(terms, u)`` (the runtime's friction compensation, J⁺ u from the step terms)
    against Pinocchio's frame Jacobians: per arm θ̇_i = J_i⁺ D(l_i)ᵀ s_bi (the Moore-Penrose
    inverse for a redundant arm; J_i⁻¹ for a six-joint one) at the tip twists of u (s_bi = s_a
    + u_i for the first r − 1 arms, the last s_a − Σ u_i), and ``velocity_dls`` with
    J_iᵀ (J_i J_iᵀ + λ² I)⁻¹ in place of J_i⁺; J θ̇ = u for the exact one."""
    system = load_system(name)
    model = SymbolicSystem(system)
    rng = np.random.default_rng(9)
    lam = 0.07
    for _ in range(5):
        th = _perturbed(system, rng)
        terms = np.array(
            model.measure(th, rng.normal(size=system.n), np.zeros(6 * system.r), np.zeros(6))[5]
        ).ravel()
        u = rng.normal(size=6 * system.r)
        rest = [u[6 + 6 * j : 12 + 6 * j] for j in range(system.r - 1)]
        tips = [u[:6] + d for d in rest] + [u[:6] - sum(rest, np.zeros(6))]
        exact, damped = [], []
        for i, (l, j_world) in enumerate(_hand_jacobians(system, th)):
            s = tips[i]
            y = np.concatenate([s[:3] + np.cross(l, s[3:]), s[3:]])  # D(l)ᵀ s_bi
            exact.append(np.linalg.pinv(j_world) @ y)
            jjt = j_world @ j_world.T + lam**2 * np.eye(6)
            damped.append(j_world.T @ np.linalg.solve(jjt, y))
        v = np.array(model.velocity(terms, u)).ravel()
        v_dls = np.array(model.velocity_dls(terms, u, lam)).ravel()
        scale = max(1.0, np.abs(v).max())
        np.testing.assert_allclose(v, np.concatenate(exact), rtol=0, atol=TOL * scale)
        np.testing.assert_allclose(v_dls, np.concatenate(damped), rtol=0, atol=TOL * scale)
        np.testing.assert_allclose(np.array(model.J(th)) @ v, u, rtol=0, atol=TOL * scale)


def test_r1_reduces_to_the_single_arm_carrying_the_object():
    """With r = 1, (6) is the arm's operational-space equation with the object as payload:
    H ṡ_a + L = τ − J_bᵀ D_e f_e. Pinocchio: the object's inertia appended to the last link at
    the grasp, ABA for θ̈, the object's classical acceleration at the grasp frame."""
    dual_sys = load_system("dual_puma560_rod")
    system = dataclasses.replace(dual_sys, arms=dual_sys.arms[:1], s_i=np.zeros(0, dtype=int))
    model = SymbolicSystem(system)
    mount = system.arms[0]
    pm = pin.Model()
    last, hand = add_arm(pm, mount.arm, mount.base)
    pm.gravity.linear = system.gravity
    grasp_in_joint = pin.SE3(mount.arm.tool) * pin.SE3(mount.grasp)
    obj = system.object
    pm.appendBodyToJoint(last, pin.Inertia(obj.mass, np.zeros(3), obj.inertia), grasp_in_joint)
    frame = pm.addFrame(pin.Frame("object", last, grasp_in_joint, pin.FrameType.OP_FRAME))
    data = pm.createData()
    rng = np.random.default_rng(6)
    for _ in range(20):
        q = _perturbed(system, rng)
        qd = rng.normal(size=6)
        tau = rng.normal(scale=20, size=6)
        qdd = pin.aba(pm, data, q, qd, tau)
        pin.forwardKinematics(pm, data, q, qd, qdd)
        pin.updateFramePlacements(pm, data)
        acc = pin.getFrameClassicalAcceleration(pm, data, frame, pin.LOCAL_WORLD_ALIGNED).vector
        h = np.array(model.H(q))
        lv = np.array(model.L(q, qd, np.zeros(6))).ravel()
        lhs = h @ acc + lv
        np.testing.assert_allclose(lhs, tau, rtol=0, atol=1e-8 * max(1, np.abs(tau).max()))


@pytest.mark.parametrize("name", ["dual_puma560_rod", "triple_puma560_plate", "dual_panda_rod"])
def test_control_products_equal_the_matrices(name):
    """The control step's τ_pm and τ_f (one inverse dynamics per arm) equal H x_p + L and
    Jᵀ J_e x_f formed from the matrix Functions (which test_system_dynamics proves against
    Pinocchio), and the manipulability equals sqrt(det(J_i J_iᵀ)) from Pinocchio's Jacobian."""
    system = load_system(name)
    model = SymbolicSystem(system)
    rng = np.random.default_rng(8)
    for _ in range(10):
        state = random_state(system, rng, null_speed=0.3)
        th, dth = state.q, state.qd
        sig = rng.normal(size=system.n)
        x_p, x_f = rng.normal(size=6 * system.r), rng.normal(size=6 * system.r)
        for lam, (tpm, tf) in (
            (None, model.control_at(th, dth, sig, x_p, x_f)),
            (0.05, model.control_dls_at(th, dth, sig, x_p, x_f, 0.05)),
        ):
            jt = np.array(model.J(th)).T
            if lam is None:
                h = np.array(model.H(th))
                lv = np.array(model.L(th, dth, sig)).ravel()
            else:  # H with the damped inverse: D J⁺_λ + Jᵀ M'_a
                d = np.array(model.arm_terms(th, dth)[3])
                h = d @ np.array(model.Jpinv_dls(th, lam)) + jt @ np.array(model.M_a(th))
                lv = np.array(model.L_dls(th, dth, sig, lam)).ravel()
            jt_je = jt @ np.array(model.J_e(th))
            scale = max(1.0, np.abs(lv).max())
            np.testing.assert_allclose(np.array(tpm).ravel(), h @ x_p + lv, atol=TOL * scale)
            np.testing.assert_allclose(np.array(tf).ravel(), jt_je @ x_f, atol=TOL * scale)
        w = np.array(model.measure(th, dth, np.zeros(6 * system.r), np.zeros(6))[4]).ravel()
        for i, (mount, q) in enumerate(zip(system.arms, system.split(th), strict=True)):
            j = ArmReference(mount.arm, system.base_gravity(i)).jacobian(q)
            assert w[i] == pytest.approx(np.sqrt(np.linalg.det(j @ j.T)), rel=1e-10)
