"""What the cell's loop does along an experiment's motion: the tracking term of the predictions.

One concept: the linear cell (``cell_model.CellLoop``) driven by the experiment's references
and by the model error that changes as the arms move, where ``cell_margins.noise_rms`` alone
holds the cell at home. Without it the synthesis scored the pose by noise alone and picked pose
bandwidths too low for the motion (the UR10 pair's 7 ms synthesis: 0.06 mm predicted, 0.45-
0.63 mm simulated).

The two drives (``tracking_response``), each sampled at the loop's period and held over
``HOLD_S`` (A^h and its held input matrix: both vary over seconds), from rest:
    references  the object's [z_d; u_d; du_d] along the path (``cell_model.CellLoop.
                closed_B_ref``): the law's feedforward against the plant's object (the
                profile's mass factor), the velocity estimator's and the delay's lag (UR10
                pair, 7 ms, rule's gains: 0.18 mm RMS over the track, 0.23-0.24 mm simulated
                over five seeds; per half second 0.73-0.93 × seed 2's);
    links       ``mismatch_sources``: each link's inertial error, a unit relative one, its
                joint torques Y_k(θ, θ̇, θ̈) π_k (Pinocchio's joint-torque regressor, the
                columns of link k, times its ten parameters; gravity included) at the tips as
                X_i τ_k (X = Λ_b J_b D⁻¹, as the bias), from the start (a run starts with
                the observer at zero: the transient of the error's rejection counts, and a
                loop without an integral keeps its sag); σ = μ / √3, the standard deviation
                of the profile's uniform ±μ factor, independent per link
                (``profile.ModelMismatch``): the expected mean square over the draws. (With
                a path this replaces ``cell_margins.Disturbances.bias``, whose links are all
                μ heavier at once; the object's weight error is the runtime's to identify
                before the run, ``identification``.)
    payload     ``payload_residual``: the identified payload's error (mass, centre of mass)
                as a wrench on the object along the path, Gaussian, its covariance that of
                the identification's least squares under the profile's wrist noise
                (predicted 0.46 / 0.15 / 1.03 mm of centre of mass on the UR10 pair, 20
                identifications on the plant 0.58 / 0.17 / 0.91 mm RMS).
The outputs: the object's pose error x_o − z_d and the internal wrench, their mean squares
over the path. Assumptions: the loop linearised at home for the whole motion (as every
cell-model figure); the path is the reference's (``ReferencePath``), not the run's; the
runtime's friction compensation and the payload's wrist compensation not in it.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

HOLD_S = 0.005
"""s: the input is held over the whole periods nearest this (the sources vary over seconds)."""


@dataclass(frozen=True)
class ReferencePath:
    """The joint path of an experiment's reference (``scenarios.Scenario.reference_path``)."""

    t: np.ndarray
    """(k,) s."""
    q: tuple
    """Per arm (k, n) joint angles."""
    qd: tuple
    """Per arm (k, n) joint velocities."""
    qdd: tuple
    """Per arm (k, n) joint accelerations."""
    object_pose: np.ndarray
    """(k, 6) the object's displacement from its start: [p − p₀; log(R R₀ᵀ)] (world)."""
    object_twist: np.ndarray
    """(k, 6) its [v; ω] at O_a (world)."""
    object_acc: np.ndarray
    """(k, 6) its [a; α] at O_a (world)."""

    def digest(self) -> str:
        """sha256 of the path (for the gain cache's key)."""
        h = hashlib.sha256()
        arrays = (self.object_pose, self.object_twist, self.object_acc)
        for a in (self.t, *self.q, *self.qd, *self.qdd, *arrays):
            h.update(np.round(np.asarray(a, dtype=float), 9).tobytes())
        return h.hexdigest()


@dataclass(frozen=True)
class Sources:
    """The independent mismatch sources along a path (module docstring)."""

    t: np.ndarray
    """(k,) s."""
    forces: np.ndarray
    """(k, 6r + 6, m) each source's forces per unit relative error: the hands' tip forces
    (6r: what the arms' dynamics miss, which their observers see) and a wrench on the object
    at O_a (6: what the law's object model misses, which the wrist sensors measure and the
    observers do not see)."""
    sigma: np.ndarray
    """(m,) each source's standard deviation (relative)."""
    normal: np.ndarray | None = None
    """(m,) True where the source is Gaussian (the payload's residual), else uniform (a
    link's ±μ); None: all uniform."""

    def joined(self, forces: np.ndarray, sigma: np.ndarray, normal: bool) -> Sources:
        """These and further sources (``forces`` (k, 6r + 6, m'), on the same samples)."""
        flags = np.zeros(len(self.sigma), bool) if self.normal is None else self.normal
        return Sources(
            self.t,
            np.concatenate([self.forces, forces], axis=2),
            np.r_[self.sigma, sigma],
            np.r_[flags, np.full(len(sigma), normal)],
        )


def mismatch_sources(system, path: ReferencePath, profile, X: list) -> Sources:
    """The sources (module docstring) of ``profile``'s mismatch along ``path``; ``X`` the
    cell's per-arm joint-torque-to-tip maps (``CellDirections.X``)."""
    from ...reference.models import arm_model

    mm = profile.mismatch
    mu = float(mm.link_mass) if mm is not None else 0.0
    k, r = len(path.t), len(system.arms)
    cols, sig = [], []
    for i, m in enumerate(system.arms):
        g = tuple(m.base[:3, :3].T @ [0.0, 0.0, -9.81])
        model = arm_model(m.arm, g, False)
        data = model.createData()
        pi = [model.inertias[j + 1].toDynamicParameters() for j in range(m.arm.n)]
        tau = np.zeros((k, m.arm.n, m.arm.n))  # sample, joint, link
        for s in range(k):
            Y = pin.computeJointTorqueRegressor(
                model, data, path.q[i][s], path.qd[i][s], path.qdd[i][s]
            )
            for j in range(m.arm.n):
                tau[s, :, j] = Y[:, 10 * j : 10 * j + 10] @ pi[j]
        for j in range(m.arm.n):
            f = np.zeros((k, 6 * r + 6))
            f[:, 6 * i : 6 * i + 6] = tau[:, :, j] @ np.asarray(X[i]).T
            cols.append(f)
            sig.append(mu / math.sqrt(3.0))
    return Sources(path.t, np.stack(cols, axis=2), np.asarray(sig))


GROUPS = ("position", "orientation", "force", "moment")
"""What the targets measure, each a group of output components (``TrackingResponse``)."""
DRAWS = 512
"""Draws of the link mismatch over which ``TrackingResponse.quantile`` is read."""
DRAW_SEED = 20261224
"""Their generator's seed: fixed, and none of the runs' mismatch seeds (0-4)."""


@dataclass(frozen=True)
class TrackingResponse:
    """The mean squares of ``tracking_response``: their expectation over the mismatch's draws
    and, per group of ``GROUPS``, the exact quadratic form in a draw δ (the relative error of
    each source): mean square = (a + 2 bᵀδ + δᵀ G δ) / n."""

    pose: np.ndarray
    """(6,) the object's position (m²) and orientation (rad²) components."""
    internal: np.ndarray
    """(r − 1, 6) the internal wrench's components f_i − f_r (N², (N m)²)."""
    forms: dict = field(default_factory=dict, repr=False)
    """group → (a, b (m,), G (m, m)) summed over the path's n samples (empty: no sources)."""
    samples: int = 1
    sigma: np.ndarray | None = None
    """(m,) the sources' standard deviations."""
    normal: np.ndarray | None = None
    """(m,) the Gaussian ones (``Sources.normal``)."""

    def mean_square(self, group: str, delta: np.ndarray) -> np.ndarray:
        """The group's mean square for draws ``delta`` ((k, m) relative errors)."""
        a, b, G = self.forms[group]
        d = np.atleast_2d(delta)
        return (a + 2.0 * d @ b + np.einsum("ki,ij,kj->k", d, G, d)) / self.samples

    def quantile(self, group: str, q: float) -> float:
        """The q-quantile of the group's mean square over ``DRAWS`` draws of the sources'
        errors (uniform of half-width √3 σ: the profile's ±μ; Gaussian of σ where
        ``normal``)."""
        if not self.forms:
            return float(self.expected(group))
        return float(np.quantile(self.mean_square(group, self.draws), q))

    @cached_property
    def draws(self) -> np.ndarray:
        """(DRAWS, m) the draws every group's quantile reads, made once."""
        rng = np.random.default_rng(DRAW_SEED)
        half = math.sqrt(3.0) * self.sigma
        d = rng.uniform(-1.0, 1.0, (DRAWS, len(half))) * half
        if self.normal is not None and self.normal.any():
            g = rng.standard_normal((DRAWS, int(self.normal.sum())))
            d[:, self.normal] = g * self.sigma[self.normal]
        return d

    def expected(self, group: str) -> float:
        """The group's expected mean square."""
        return float(
            {
                "position": self.pose[:3].sum(),
                "orientation": self.pose[3:].sum(),
                "force": self.internal[:, :3].sum(),
                "moment": self.internal[:, 3:].sum(),
            }[group]
        )


def _rows(r: int) -> dict:
    """Per group its rows of the stacked outputs [pose error (6); internal (6(r − 1))]."""
    internal = np.arange(6 * (r - 1)).reshape(r - 1, 6) + 6
    return {
        "position": np.arange(3),
        "orientation": np.arange(3, 6),
        "force": internal[:, :3].ravel(),
        "moment": internal[:, 3:].ravel(),
    }


def tracking_response(
    cell, path: ReferencePath, sources: Sources | None = None
) -> TrackingResponse:
    """The closed loop's response along ``path`` (module docstring): the references' and,
    with ``sources``, the link mismatch's (their expected mean squares, and their exact
    quadratic forms in a draw), over the path."""
    from .cell_model import internal_map

    A = cell.closed_A()
    npl, r = cell.n_plant, cell.r
    n6 = 6 * r
    Bd = np.r_[np.hstack([cell._Bd, cell._Bd_object]), np.zeros((A.shape[0] - npl, n6 + 6))]
    B = np.hstack([cell.closed_B_ref(), Bd])
    h = max(1, int(round(HOLD_S / cell.T)))
    Ah, Bh = np.eye(A.shape[0]), np.zeros_like(B)
    for _ in range(h):  # A^h and Σ_{i<h} A^i B
        Bh = Bh + Ah @ B
        Ah = A @ Ah
    Bh_ref, Bh_d = Bh[:, :18], Bh[:, 18:]
    times = np.arange(0.0, path.t[-1] + 1e-12, h * cell.T)
    refs = np.hstack([path.object_pose, path.object_twist, path.object_acc])
    ref = _resampled(path.t, refs, times)
    # the outputs: the pose error (state's object block less the reference) and the internal
    # wrench, stacked
    Co = np.zeros((6 + 6 * (r - 1), A.shape[0]))
    Co[:6, n6 : n6 + 6] = np.eye(6)
    Co[6:, :npl] = internal_map(r) @ cell._C[:n6]
    m = 0 if sources is None else sources.forces.shape[2]
    if m:
        flat = _resampled(sources.t, sources.forces.reshape(len(sources.t), -1), times)
        u = flat.reshape(len(times), n6 + 6, m)  # from the start: the observer starts at 0
    # one state per drive, stepped together: the references' (column 0) and each source's
    sig = np.zeros(0) if sources is None else np.asarray(sources.sigma, dtype=float)
    X = np.zeros((A.shape[0], 1 + m))
    rows = _rows(r)
    acc = {g: (0.0, np.zeros(m), np.zeros((m, m))) for g in GROUPS}
    comp = np.zeros(Co.shape[0])  # expected: the references' plus Σ σ_k² of the sources'
    for s in range(len(times)):  # the state at times[s] against the reference there
        O = Co @ X
        O[:6, 0] -= ref[s, :6]
        comp += O[:, 0] ** 2 + (O[:, 1:] ** 2) @ (sig**2)
        for g, idx in rows.items():
            e, E = O[idx, 0], O[idx, 1:]
            a, b, G = acc[g]
            acc[g] = (a + float(e @ e), b + E.T @ e, G + E.T @ E)
        X = Ah @ X
        X[:, 0] += Bh_ref @ ref[s]
        if m:
            X[:, 1:] += Bh_d @ u[s]
    n = len(times)
    comp = comp / n
    return TrackingResponse(
        pose=comp[:6],
        internal=comp[6:].reshape(r - 1, 6),
        forms=acc if m else {},
        samples=n,
        sigma=sig if m else None,
        normal=None if not m or sources.normal is None else np.asarray(sources.normal, bool),
    )


def _resampled(t: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(len(at), c) the columns of ``values`` (k, c) interpolated linearly at ``at``."""
    return np.stack([np.interp(at, t, values[:, c]) for c in range(values.shape[1])], axis=1)


__all__ = [
    "DRAWS",
    "GROUPS",
    "HOLD_S",
    "ReferencePath",
    "Sources",
    "TrackingResponse",
    "mismatch_sources",
    "tracking_response",
]
