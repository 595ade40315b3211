"""A redundant arm's home moved along its self-motion (``description.self_motion``), checked
with Pinocchio's own kinematics of the Panda's URDF: the hand stays at its pose, the joints
stay clear of their limits, and the hand Jacobian's σ_min/σ_max rises to a local maximum along
the null space (or to the limits' boundary). A six-joint arm is returned as it came."""

from __future__ import annotations

import numpy as np
import pytest

from generator.description import inverse_kinematics as ik
from generator.description.arm import load_arm
from generator.description.closure import CONVERGED, margin
from generator.description.self_motion import best_conditioned, null_space

from helpers import fk_of

POSE_TOL = 1e-9
"""m and rad: Pinocchio's hand pose against the target (the ascent's pull-back converges to
1e-10 in its own kinematics; 10× for the two codes' rounding)."""
NEIGHBOUR = 0.05
"""rad: the null-space step either side at which the result must not be beaten while still
clear of the limits (the ascent's last step is below 1e-3 rad; a coarser probe is robust to the
finite-difference gradient's resolution)."""


def _cond(J: np.ndarray) -> float:
    sv = np.linalg.svd(J, compute_uv=False)
    return float(sv[-1] / sv[0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_panda_home_climbs_its_self_motion(seed):
    arm, pin_fk = load_arm("panda"), fk_of("panda")
    rng = np.random.default_rng(seed)
    feasible = lambda q: margin(arm, q) >= 1.0  # noqa: E731
    while True:  # a target reachable clear of the limits, and a different start for it
        q_t = ik.random_configuration(arm, rng)
        start = ik.solve(arm, pin_fk(q_t), ik.random_configuration(arm, rng))
        if feasible(q_t) and start.error < CONVERGED and feasible(start.q):
            break
    target = pin_fk(q_t)
    q = best_conditioned(arm, start.q, target, feasible, CONVERGED)
    T = pin_fk(q)
    assert np.abs(T[:3, 3] - target[:3, 3]).max() < POSE_TOL
    assert np.abs(T[:3, :3] - target[:3, :3]).max() < POSE_TOL
    assert feasible(q)
    before, after = _cond(pin_fk.jacobian(start.q)), _cond(pin_fk.jacobian(q))
    assert after > before, (before, after)
    v = null_space(arm, q)[:, 0]
    for side in (1.0, -1.0):
        s = ik.solve(arm, target, q + side * NEIGHBOUR * v)
        if s.error < CONVERGED and feasible(s.q):
            assert _cond(pin_fk.jacobian(s.q)) <= after + 1e-9


def test_six_joint_arm_is_returned_unchanged():
    arm = load_arm("puma560")
    q = np.array([0.1, -1.2, 1.3, -1.7, -1.5, 0.2])
    out = best_conditioned(arm, q, np.eye(4), lambda q: True, CONVERGED)
    assert np.array_equal(out, q)
