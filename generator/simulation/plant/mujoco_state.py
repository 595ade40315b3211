"""The MuJoCo plant's state layout against MuJoCo's own (see ``mujoco_plant``'s docstring):
the object's quaternion order and the free joint's velocity frame, and the rotation helpers
both need."""

from __future__ import annotations

import math

import numpy as np


def quat_xyzw_to_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """The rotation of a quaternion (x, y, z, w), not necessarily unit."""
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n
    return np.array(
        [
            [1.0 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
            [s * (x * y + z * w), 1.0 - s * (x * x + z * z), s * (y * z - x * w)],
            [s * (x * z - y * w), s * (y * z + x * w), 1.0 - s * (x * x + y * y)],
        ]
    )


def log3(R: np.ndarray) -> np.ndarray:
    """Rotation vector of R (angle < π), accurate for small angles."""
    a = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * math.sqrt(a @ a)  # sin θ
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos θ
    theta = math.atan2(s, c)
    if s < 1e-12:
        return 0.5 * a  # θ → 0: log R ≈ vee(R − Rᵀ)/2
    return (theta / (2.0 * s)) * a


def to_mujoco(q: np.ndarray, v: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) of MuJoCo for the plant's (q, v), n arm joints."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    qpos = np.empty(n + 7)
    qpos[: n + 3] = q[: n + 3]
    x, y, z, w = q[n + 3 : n + 7]
    qpos[n + 3 :] = (w, x, y, z)
    R = quat_xyzw_to_matrix(x, y, z, w)
    qvel = np.empty(n + 6)
    qvel[:n] = v[:n]
    qvel[n : n + 3] = R @ v[n : n + 3]
    qvel[n + 3 :] = v[n + 3 : n + 6]
    return qpos, qvel


def from_mujoco(qpos: np.ndarray, qvel: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The plant's (q, v) from MuJoCo's (qpos, qvel), the quaternion normalised."""
    q = np.empty(n + 7)
    q[: n + 3] = qpos[: n + 3]
    w, x, y, z = qpos[n + 3 : n + 7]
    nrm = math.sqrt(w * w + x * x + y * y + z * z)
    q[n + 3 :] = (x / nrm, y / nrm, z / nrm, w / nrm)
    R = quat_xyzw_to_matrix(x, y, z, w)
    v = np.empty(n + 6)
    v[:n] = qvel[:n]
    v[n : n + 3] = R.T @ qvel[n : n + 3]
    v[n + 3 :] = qvel[n + 3 : n + 6]
    return q, v
