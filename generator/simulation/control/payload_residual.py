"""What the payload identification leaves: its estimate's error as a wrench on the object.

One concept: the statistics of ``identification``'s least squares under the profile's wrist
noise, and the wrench their error puts on the object along an experiment's path (the tracking
term's last sources, ``tracking``).

The estimate (multiarm_runtime.h, ctrl_payload_end; docs/model.md#payload-identification)
solves A x = f_a for x = (m, m c) over the samples of ``identification.POSES``: per pose p,
with g_p gravity in Σa, the summed static wrench of the hands on the object at O_a in Σa is
    f_a = [−g_p m; [g_p]× m c]   (A_p = [−g_p 0; 0 [g_p]×]),
measured through each hand's sensor at O_hi in hand axes (f_a = Σ_i D_i f_h,i, D_i the
grasp's constant rotation and lever l_hi). Its errors, both Gaussian:
    noise  every sample's own, white: cov S_w = Σ_i D_i diag(σ_f², σ_m²) D_iᵀ;
    tare   the bias the tare measured over ``TARE_SAMPLES`` readings, subtracted from every
           sample: the same error in all of them, cov S_t = S_w / TARE_SAMPLES (the hands do
           not move against the object, so D_i is the same at every pose).
With N = Σ_p n A_pᵀ A_p (n samples per pose) the estimate's covariance is
    Σ_x = N⁻¹ (Σ_p n A_pᵀ S_w A_p) N⁻¹ + N⁻¹ (Σ_p n A_pᵀ) S_t (Σ_p n A_p) N⁻¹.
During the run the law compensates the object's weight with x̂: the object carries the
difference, −W_g(x̂ − x; R(t)) with W_g(δm, δ(mc); R) = [δm g_w; (R δ(mc)) × g_w] at O_a
(world): a wrench on the object (``cell_model.CellLoop``'s object input), not at the hands.
It is constant at a constant orientation, so the pose PD keeps a static error against it
(the object's rotation about a grasp axis of small inertia: UR10 pair, 0.28 mm of centre of
mass at 5 kg is 0.32° at K_p 45 s⁻²) unless an integral removes it (the runtime's pose
integral, ``Gains.ki_z``); the hands' observers do not see it, the wrist sensors measure it.
The sources are Σ_x's principal directions (σ_k = √λ_k), drawn Gaussian.
Assumptions: the poses at their static equilibria (the grasp's sag, the encoders' quantum left
out); the moment of inertia is not identified (static wrenches cannot see it) and its error
acts only with acceleration (left out).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...description import spatial
from .identification import SAMPLES_PER_POSE, TARE_SAMPLES, identification_poses

GRAVITY = np.array([0.0, 0.0, -9.81])


def sensor_maps(system) -> list[np.ndarray]:
    """Per hand D_i (6, 6): its sensor's wrench (at O_hi, hand axes) to the wrench at O_a in
    Σa axes."""
    out = []
    for m in system.arms:
        R_ha, l = m.grasp[:3, :3], m.grasp[:3, 3]  # Σa in hand axes, O_hi → O_a
        R = R_ha.T
        D = np.zeros((6, 6))
        D[:3, :3] = R
        D[3:, 3:] = R
        D[3:, :3] = -R @ spatial.skew(l)  # m_Oa = m − l × f, in Σa axes
        out.append(D)
    return out


def residual_covariance(
    system,
    profile,
    samples_per_pose: int = SAMPLES_PER_POSE,
    tare_samples: int = TARE_SAMPLES,
) -> np.ndarray:
    """Σ_x (4, 4) of the estimate's error (δm, δ(m c)) under ``profile``'s wrist noise (module
    docstring); zeros without sensor noise."""
    from ...reference.closed_chain import home_object_pose

    s = profile.sensors
    if s is None or (s.force_std == 0.0 and s.moment_std == 0.0):
        return np.zeros((4, 4))
    S = np.diag([float(s.force_std) ** 2] * 3 + [float(s.moment_std) ** 2] * 3)
    Sw = sum(D @ S @ D.T for D in sensor_maps(system))
    St = Sw / float(tare_samples)
    n = float(samples_per_pose)
    N, Nw, Asum = np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 6))
    for T in identification_poses(home_object_pose(system)):
        g = T[:3, :3].T @ GRAVITY
        A = np.zeros((6, 4))
        A[:3, 0] = -g
        A[3:, 1:] = spatial.skew(g)
        N += n * A.T @ A
        Nw += n * A.T @ Sw @ A
        Asum += n * A.T
    Ni = np.linalg.inv(N)
    return Ni @ Nw @ Ni + Ni @ Asum @ St @ Asum.T @ Ni


def object_wrench(dx: np.ndarray, R: np.ndarray) -> np.ndarray:
    """W_g (6,) at O_a, world axes, of an error dx = (δm, δ(m c)) at the object's rotation R."""
    return np.r_[dx[0] * GRAVITY, np.cross(R @ dx[1:], GRAVITY)]


def residual_sources(system, path, cov: np.ndarray):
    """(forces (k, 6r + 6, m), σ (m,)): the residual's principal directions along ``path``
    (a ``tracking.ReferencePath``) as ``tracking.Sources`` holds them: the wrench −W_g on the
    object (module docstring), none at the tips; m = 0 when ``cov`` is zero."""
    from ...reference.closed_chain import home_object_pose

    lam, V = np.linalg.eigh(0.5 * (cov + cov.T))
    keep = lam > 1e-12 * max(float(lam.max()), 1e-300)
    lam, V = lam[keep], V[:, keep]
    r, k = len(system.arms), len(path.t)
    R0 = home_object_pose(system)[:3, :3]
    forces = np.zeros((k, 6 * r + 6, len(lam)))
    for s in range(k):
        R = pin.exp3(np.asarray(path.object_pose[s, 3:], dtype=float)) @ R0
        for j in range(len(lam)):
            forces[s, 6 * r :, j] = -object_wrench(V[:, j], R)
    return forces, np.sqrt(lam)


__all__ = [
    "object_wrench",
    "residual_covariance",
    "residual_sources",
    "sensor_maps",
]
