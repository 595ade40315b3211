"""The self-motion of a redundant arm: moving its joints without moving its hand, to the
best-conditioned posture for a fixed hand pose.

An arm with n > 6 joints reaches a hand pose along an (n − 6)-dimensional set of postures.
``multiarm close`` solves a home by inverse kinematics from a start and would keep whichever
point of that set the iteration ended on: just above the conditioning threshold, say. Here the
posture climbs the conditioning σ_min/σ_max of the hand Jacobian along the Jacobian's null
space (a projected-gradient ascent, the gradient by central differences along each null
direction: one per redundant joint), each step pulled back onto the hand pose by the inverse
kinematics, and kept only when the conditioning rises and the joints stay ``feasible`` (clear
of their limits): the home the experiments' moves then start from has the most room in its
worst direction that the arm's redundancy gives."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import inverse_kinematics as ik
from .arm import ArmDescription
from .kinematics import hand_jacobian

ITERATIONS = 60
"""Ascent steps at most: from a random posture the conditioning of the arms tried (Panda)
levels off within about 20."""
FIRST_STEP = 0.2
"""rad: the first step's length along the null space; halved after a step that does not
improve, doubled (up to it) after one that does."""
SMALLEST_STEP = 1e-3
"""rad: the ascent stops when the step has shrunk below this (the conditioning changes there by
less than its finite-difference gradient resolves)."""
DIFFERENCE = 1e-5
"""rad: the central difference's half step (the conditioning's curvature over it is below the
rounding of its SVD)."""


def conditioning(arm: ArmDescription, q: np.ndarray) -> float:
    """σ_min / σ_max of the hand Jacobian at q."""
    sv = np.linalg.svd(hand_jacobian(arm, q), compute_uv=False)
    return float(sv[-1] / sv[0])


def null_space(arm: ArmDescription, q: np.ndarray) -> np.ndarray:
    """(n, n − 6) orthonormal basis of the hand Jacobian's null space at q (the joint motions
    that leave the hand where it is, to first order)."""
    _, _, vt = np.linalg.svd(hand_jacobian(arm, q))
    return vt[6:].T


def best_conditioned(
    arm: ArmDescription,
    q: np.ndarray,
    target: np.ndarray,
    feasible: Callable[[np.ndarray], bool],
    tolerance: float,
) -> np.ndarray:
    """The posture reached from q by the ascent (module docstring) for the hand pose
    ``target`` (arm base frame, as ``inverse_kinematics.solve``); q itself for an arm without
    redundancy. Every posture returned puts the hand at ``target`` within ``tolerance`` (pose
    error, as ``Solution.error``: a step whose pull-back does not get there is refused like one
    that lowers the conditioning)."""
    q = np.asarray(q, dtype=float)
    if arm.n <= 6:
        return q
    best, step = conditioning(arm, q), FIRST_STEP
    for _ in range(ITERATIONS):
        if step < SMALLEST_STEP:
            break
        N = null_space(arm, q)
        grad = np.array(
            [
                conditioning(arm, q + DIFFERENCE * v) - conditioning(arm, q - DIFFERENCE * v)
                for v in N.T
            ]
        )
        if not np.any(grad):
            break
        direction = N @ (grad / np.linalg.norm(grad))
        trial = ik.solve(arm, target, q + step * direction)
        value = conditioning(arm, trial.q)
        if trial.error <= tolerance and value > best and feasible(trial.q):
            q, best, step = trial.q, value, min(2.0 * step, FIRST_STEP)
        else:
            step *= 0.5
    return q


__all__ = ["best_conditioned", "conditioning", "null_space"]
