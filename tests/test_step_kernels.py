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
from generator.model.symbolic_arm import ArmModelOptions, SymbolicArm, wrist_centre
from generator.model.symbolic_system import ArmType, geometry_vector
from generator.reference import ArmReference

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
        f_h, w_p, y_f, m_x, n_r = (rng.normal(size=6) for _ in range(5))
        sig, lam = rng.normal(size=n), 0.05
        geom = geometry_vector(base, grasp)
        # ---- reference, world frame
        rb = base[:3, :3]
        t_h = ref.fk(q)
        r_h, p_h = rb @ t_h[:3, :3], rb @ t_h[:3, 3] + base[:3, 3]
        blk = np.kron(np.eye(2), rb)
        j_h = blk @ ref.jacobian(q)
        acc = blk @ ref.Jdot_qdot(q, qd)
        d_m, e_m = ref.mass_matrix(q), ref.bias(q, qd)
        l = r_h @ grasp[:3, 3]
        j_b = np.linalg.inv(_stick(l)).T @ j_h
        w = j_h[3:] @ qd
        b = np.concatenate([acc[:3] + np.cross(acc[3:], l) + np.cross(w, np.cross(w, l)), acc[3:]])
        jp = np.linalg.pinv(j_h)
        for damped in (False, True):
            if damped:
                jp = j_h.T @ np.linalg.inv(j_h @ j_h.T + lam**2 * np.eye(6))
            p = jp @ _stick(l).T
            tau_p = d_m @ p @ w_p + j_b.T @ m_x
            tau_f = j_b.T @ y_f
            tau_m = e_m - d_m @ p @ b + j_b.T @ n_r
            if n > 6:
                tau_m = tau_m + d_m @ (np.eye(n) - jp @ j_h) @ sig
            # ---- kernels
            meas = at.step_measure(q, qd, geom, f_h)
            args = (meas[5], sig, w_p, y_f, m_x, n_r)
            got = at.step_torque_dls(*args, lam) if damped else at.step_torque(*args)
            scale = max(1.0, np.abs(tau_m).max(), np.abs(tau_p).max())
            for g, want in zip(got, (tau_p + tau_m, tau_f), strict=True):
                np.testing.assert_allclose(np.array(g).ravel(), want, rtol=0, atol=TOL * scale)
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
