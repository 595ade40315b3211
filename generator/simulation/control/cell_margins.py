"""Margins and noise response of the whole cell's loop, channel by channel.

One concept: what ``cell_model.CellLoop`` says about a law's robustness and accuracy, read
where a control engineer reads them.

Channels (loop-at-a-time: one channel broken at the plant input, every other one closed)
    joint  (the constraint of ``synthesis``) one joint of one arm: where a gain error enters a
           real cell (a motor's torque constant, a drive's current loop, a wrong link inertia
           on that axis), the classical loop-at-a-time of a MIMO loop at its actuators. The
           cell's plant input is each hand's tip force F; joint torques act there as F = X τ
           (X = Λ_b J_b D⁻¹, dynamically consistent) and the law's forces are applied as
           τ = J_bᵀ F, X J_bᵀ = I.
    law    (reported) the law's own coordinates: the tip forces in mass-normalised inputs ũ,
           F = S ũ, S = blockdiag(Λ_i^½) (the law commands accelerations through Λ_i), split
           as the law splits the motion (U: means and differences), for each axis j of x, y,
           z, rx, ry, rz: object v = (e_j, …, e_j)/√r ("position" when S_e,j = 1, "contact"
           when the row is force controlled) and internal v = (e_i − 1/r Σ_k e_k)_j / norm for
           hand i (for two arms once). These are coupled through the hands' inertias (mirrored
           arms couple the object's y with the internal rz, say), so a channel's margin can be
           set by another loop's dynamics; the joint channels are the physical ones. (Broken
           in raw tip-force axes instead, opening one axis leaves the others commanding Λ's
           coupling terms alone: the rest of the loop is unstable on its own and every margin
           is that artefact, about 1 dB on the dual PUMA for any gains.)
    Broken at v (a channel of inputs ũ with F = P_in ũ, ũ_applied = P_out F_a, P_in P_out = I):
    the plant takes P_in [(I − v vᵀ) P_out F_a + v w], the loop's output is vᵀ P_out F_a,
    L = −(output)/w. GM and PM as ``force_loop.margins`` reads them off L(e^{jθ}), with the
    closed loop's spectral radius. The cell's couplings (mirrored arms, the hands' rotations
    about O_a, the object) are in every channel: what the one-direction cuts of
    ``loop_model`` leave out (holding the object fixed under an internal mode, they find the
    dual PUMA's rotational hand modes at 40-45 rad/s unstable, where the whole cell is not).

Noise response (``noise_rms``): the closed loop driven by the profile's disturbances, each
stated as a stationary process, the RMS of the true internal wrench (the springs' forces as
differences, what the targets measure) from the discrete Lyapunov equation:
    wrist    white noise on every measured wrench component, σ the profile's force_std and
             moment_std;
    encoders the quantisation of each joint, uniform of width q (variance q²/12, white), at O_a
             through the tip Jacobian J_b;
    bias     the profile's model error as a constant joint torque: the links μ heavier (μ g(θ)
             at home, μ the link-mass mismatch) and the object's weight error (the
             profile's object-mass mismatch) shared by the hands, at the tips as X τ (X =
             Λ_b J_b D⁻¹, the map of the joints' friction); its steady state is added in
             quadrature: only an integral removes it, so a law without the observer keeps
             a static pose error.
    tracking (with an experiment's path) the loop driven along the experiment's reference and
             the link mismatch's change along it (``tracking``: the velocity estimator's and
             the delay's lag under the feedforward, the object's mass error, each link's
             inertial error as the arms move, and the identified payload's residual,
             ``payload_residual``), its mean squares added.
The internal wrench is what the targets measure (``cell_model.internal_map``: f_i − f_r, the
r − 1 differences together); until this was so it was each hand's difference from the mean,
half of it at r = 2, which read as a model 0.4-0.9 × the simulated. Against full runs (track,
five seeds, Pinocchio plant; predicted / simulated): UR10 pair, the rule's gains, 1 ms
1.67 N / 1.69-1.84 N and 0.209 / 0.19-0.255 N m; 7 ms 0.95 / 0.69-0.77 N and 0.186 /
0.117-0.141 N m (the rule's 26° phase margin: a resonant loop the linear model overstates);
dual Panda, synthesised gains, 7 ms 0.50 / 0.48-0.51 N, 0.085 / 0.082-0.109 N m. The
position is mostly the tracking term's (UR10 pair, rule, 7 ms: 0.03 mm without it, 0.18 mm
with it, 0.23-0.24 mm simulated).
A slowly varying torque sized by μ g (0.5 Hz) was
tried in place of the tracking term and over-predicted five-fold (UR10 pair 0.69 N m).
These are stated equivalents, not the plant's exact disturbances (the sensor bias is constant
and rejected by the integrals; the friction the runtime identifies is a feedforward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import force_loop as fl
from . import payload_residual, tracking
from .cell_model import CellLoop, _lever_map, internal_map


@dataclass(frozen=True)
class Channel:
    """One channel of the cell at the plant input (module docstring)."""

    kind: str
    """"position", "contact" or "internal"."""
    axis: int
    """0-5: x, y, z, rx, ry, rz (world, at O_a)."""
    vector: np.ndarray
    """Unit 6r-vector at the plant input."""
    hand: int | None = None
    """The internal channel's hand (None: an object channel)."""

    @property
    def label(self) -> str:
        if self.kind == "joint":
            return f"joint {self.axis + 1} arm {self.hand}"
        name = "x y z rx ry rz".split()[self.axis]
        return f"{self.kind} {name}" + ("" if self.hand is None else f" hand {self.hand}")


def channels(r: int, s_e) -> list[Channel]:
    """The object channels (position or contact by ``s_e``) and the internal ones of r hands."""
    out = []
    for j in range(6):
        v = np.zeros(6 * r)
        v[j::6] = 1.0 / math.sqrt(r)
        out.append(Channel("position" if s_e[j] else "contact", j, v))
    for i in range(r if r > 2 else 1):
        for j in range(6):
            v = np.zeros(6 * r)
            v[j::6] = -1.0 / r
            v[6 * i + j] += 1.0
            out.append(Channel("internal", j, v / np.linalg.norm(v), hand=i))
    return out


def mass_weighting(cell: CellLoop) -> tuple[np.ndarray, np.ndarray]:
    """(S, S⁻¹), S = blockdiag(Λ_i^½): tip forces F = S ũ from mass-normalised inputs ũ."""
    n6 = 6 * cell.r
    S, Si = np.zeros((n6, n6)), np.zeros((n6, n6))
    for i, lam in enumerate(cell._lam):
        w, V = np.linalg.eigh(0.5 * (lam + lam.T))
        a = slice(6 * i, 6 * i + 6)
        S[a, a] = V @ np.diag(np.sqrt(w)) @ V.T
        Si[a, a] = V @ np.diag(1.0 / np.sqrt(w)) @ V.T
    return S, Si


class BrokenLoop:
    """The cell broken at one channel, as ``force_loop.margins`` reads a loop: its
    ``loop_response`` L(e^{jθ}) (given, on ``theta``) and the closed loop's ``radius``."""

    def __init__(self, T: float, theta: np.ndarray, L: np.ndarray, radius: float, label: str):
        self.T, self.label = T, label
        self._theta, self._L, self._radius = np.asarray(theta), np.asarray(L), radius

    def radius(self) -> float:
        return self._radius

    def loop_response(self, theta: np.ndarray) -> np.ndarray:
        if theta is not self._theta and not np.array_equal(theta, self._theta):
            raise ValueError("BrokenLoop: L is known on its own frequency grid only")
        return self._L


SEARCH_THETA = np.geomspace(1e-3, math.pi, 700)
"""A coarser grid than ``force_loop.THETA`` for the synthesis' search (1.2 % steps: a grasp
mode of ζ 0.06 spans ten; the final margins are read on the fine grid)."""


def joint_map(cell: CellLoop) -> tuple[np.ndarray, np.ndarray]:
    """(P_in, P_out): tip forces F = X τ from joint torques (X = Λ_b J_b D⁻¹ per arm, the
    dynamically consistent map) and the torques τ = J_bᵀ F the law's forces are applied as;
    X J_bᵀ = I, so the unbroken loop is the cell's."""
    n6, nj = 6 * cell.r, sum(X.shape[1] for X in cell.cd.X)
    P_in, P_out = np.zeros((n6, nj)), np.zeros((nj, n6))
    j = 0
    for i, (X, Jb) in enumerate(zip(cell.cd.X, cell.cd.cell.tip_jacobian, strict=True)):
        n = X.shape[1]
        P_in[6 * i : 6 * i + 6, j : j + n] = X
        P_out[j : j + n, 6 * i : 6 * i + 6] = Jb.T
        j += n
    return P_in, P_out


def joint_channels(cell: CellLoop) -> list[Channel]:
    """One channel per joint of every arm (a motor's torque gain)."""
    nj = [X.shape[1] for X in cell.cd.X]
    out, k = [], 0
    for i, n in enumerate(nj):
        for j in range(n):
            v = np.zeros(sum(nj))
            v[k] = 1.0
            out.append(Channel("joint", j, v, hand=i))
            k += 1
    return out


def broken_loops(
    cell: CellLoop, chans: list[Channel], theta: np.ndarray, maps=None
) -> list[BrokenLoop]:
    """Every channel's L from ONE complex Schur form of the closed loop A: breaking channel v
    removes the rank-one term b_v c_v (b_v = B_d P_in v at the plant input, c_v = vᵀ P_out
    times the law's applied forces; ``maps`` (P_in, P_out), default ``mass_weighting``), so
    with T_v = c_v (zI − A)⁻¹ b_v (Sherman–Morrison) the broken loop's transfer is
    T_v / (1 + T_v) and L = −T_v / (1 + T_v). Back substitution on the triangular factor
    (the delay line makes A defective: no eigenvector basis)."""
    Kcy, Kcc, Kay, Kac = cell.controller_matrices()
    S, Si = maps if maps is not None else mass_weighting(cell)
    # the unbroken loop through the same maps (P_in P_out = I to rounding: X J_bᵀ = Λ Λ⁻¹)
    Bw = cell._Bd @ S @ Si
    A = cell._pin_unused(
        np.block([[cell._Ad + Bw @ Kay @ cell._C, Bw @ Kac], [Kcy @ cell._C, Kcc]])
    )
    nc = Kcc.shape[0]
    V = np.array([ch.vector for ch in chans]).T  # (6r, m)
    Bm = np.vstack([cell._Bd @ S @ V, np.zeros((nc, V.shape[1]))])
    Cm = np.hstack([V.T @ Si @ Kay @ cell._C, V.T @ Si @ Kac])
    # balanced first (a diagonal similarity: the states span forces of 1e2 N and
    # displacements of 1e-6 m, and unbalanced the Schur factor loses digits), then the Schur
    # factor: the response's error is then ~1e-9 of the direct solve's
    Ab, (scale, perm) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Tq, Z = scipy.linalg.schur(Ab, output="complex")
    Bt, Ct = Z.conj().T @ (Bm / scale[:, None]), (Cm * scale[None, :]) @ Z
    z = np.exp(1j * np.asarray(theta))
    n, m = Bt.shape
    X = np.zeros((n, m, len(z)), dtype=complex)
    for i in range(n - 1, -1, -1):
        acc = Bt[i][:, None] + np.tensordot(Tq[i, i + 1 :], X[i + 1 :], axes=(0, 0))
        X[i] = acc / (z - Tq[i, i])
    Tv = np.einsum("kn,nkf->kf", Ct, X)
    rho = float(np.max(np.abs(np.diag(Tq))))  # the eigenvalues, off the Schur form
    return [
        BrokenLoop(cell.T, theta, -Tv[k] / (1.0 + Tv[k]), rho, ch.label)
        for k, ch in enumerate(chans)
    ]


def channel_margins(
    cell: CellLoop,
    kinds: tuple[str, ...] | None = None,
    theta: np.ndarray = fl.THETA,
    basis: str = "joint",
) -> dict[str, fl.Margins]:
    """Per channel label the margins: ``basis`` "joint" (every joint of every arm: the
    actuators, where a gain error enters) or "law" (the law's coordinates, mass-normalised;
    ``kinds`` restricts them)."""
    if basis == "joint":
        chans, maps = joint_channels(cell), joint_map(cell)
    elif basis == "law":
        chans = [ch for ch in channels(cell.r, cell.law.s_e) if kinds is None or ch.kind in kinds]
        maps = mass_weighting(cell)
    else:
        raise ValueError(f"basis: 'joint' or 'law', not {basis!r}")
    return {bl.label: fl.margins(bl, theta) for bl in broken_loops(cell, chans, theta, maps)}


def by_kind(margins: dict[str, fl.Margins]) -> dict[str, fl.Margins]:
    """The worst margins per kind ("joint"; or "position", "contact", "internal")."""
    groups: dict[str, list] = {}
    for label, m in margins.items():
        groups.setdefault(label.split()[0], []).append(m)
    return {k: fl.worst(v) for k, v in groups.items()}


@dataclass(frozen=True)
class Disturbances:
    """The stationary disturbances of ``noise_rms`` (module docstring)."""

    force_std: float = 0.0
    """N per wrist force component (white, per sample)."""
    moment_std: float = 0.0
    """N m per wrist moment component."""
    encoder_resolution: float = 0.0
    """rad: the encoders' quantum q."""
    bias: tuple = ()
    """Per arm (n,): a constant joint torque the model misses (N m): the links μ heavier
    (μ g(θ) at home) and the object's weight error carried by each hand (J_bᵀ of
    (0, 0, −Δm_o g / r) at O_a). Only an integral (the observer's, the force PI's) removes
    it; a loop without one keeps a static error."""
    path: object = None
    """The experiment's ``tracking.ReferencePath`` (None: the cell held at home): the
    tracking term, the loop driven along it (``tracking.tracking_response``)."""
    sources: object = None
    """``tracking.Sources`` of the link mismatch along ``path`` (with it)."""
    quantile: float | None = None
    """With a path: the tracking term's mean squares at this quantile of the link mismatch's
    draws (``tracking.TrackingResponse.quantile``, each target's group on its own); None:
    their expectation."""

    @classmethod
    def of_profile(
        cls, profile, system, cell: fl.CellInertia | None = None, path=None, X=None
    ) -> Disturbances:
        """The profile's wrist noise, encoder resolution and model error on ``system``;
        ``cell`` its ``force_loop.cell_inertia`` when already computed; with ``path`` (a
        ``tracking.ReferencePath``) and ``X`` (``CellDirections.X``) the tracking term."""
        from ...reference.models import ArmReference

        s, enc, mm = profile.sensors, profile.encoders, profile.mismatch
        bias = []
        mu = float(mm.link_mass) if mm is not None else 0.0
        dm = float(system.object.mass) * (float(mm.object_mass) if mm is not None else 0.0)
        cell = cell or fl.cell_inertia(system)
        for m, Jb in zip(system.arms, cell.tip_jacobian, strict=True):
            ref = ArmReference(m.arm, gravity=tuple(m.base[:3, :3].T @ [0.0, 0.0, -9.81]))
            g = ref.bias(m.home, np.zeros(m.arm.n))
            weight = np.array([0.0, 0.0, -9.81 * dm / len(system.arms), 0.0, 0.0, 0.0])
            bias.append(mu * g + Jb.T @ weight)
        return cls(
            force_std=float(s.force_std) if s is not None else 0.0,
            moment_std=float(s.moment_std) if s is not None else 0.0,
            encoder_resolution=float(enc.resolution) if enc is not None else 0.0,
            bias=tuple(bias),
            path=path,
            sources=None if path is None else _sources(system, path, profile, X),
        )


def _sources(system, path, profile, X) -> tracking.Sources:
    """The tracking term's sources: the links' mismatch and, on a profile whose runs identify
    the payload (every non-ideal one, ``closed_loop.prepare``), the estimate's residual."""
    from .gains import is_ideal

    src = tracking.mismatch_sources(system, path, profile, X)
    if is_ideal(profile):
        return src
    forces, sigma = payload_residual.residual_sources(
        system, path, payload_residual.residual_covariance(system, profile)
    )
    return src.joined(forces, sigma, normal=True) if len(sigma) else src


@dataclass(frozen=True)
class NoiseResponse:
    """Predicted RMS of what the targets measure: the internal wrench (the true springs'
    wrenches f_i − f_r, ``cell_model.internal_map``) and the object's pose (its displacement
    from the reference)."""

    force: float
    """N: the internal force's RMS (the norm of the r − 1 forces f_i − f_r together, as
    ``metrics`` takes it)."""
    moment: float
    """N m: the internal moment's."""
    position: float = 0.0
    """m: the object's position."""
    orientation: float = 0.0
    """rad: the object's orientation (small-angle vector)."""
    contact: float = 0.0
    """N: the environment's force along its normal (0 without an environment)."""

    def score(self, targets: dict[str, float]) -> float:
        """The largest RMS as a fraction of its target (``targets``: force N, moment N m,
        position m, orientation rad; a quantity without a target does not count)."""
        return max(getattr(self, k) / v for k, v in targets.items())


def noise_rms(cell: CellLoop, dist: Disturbances) -> NoiseResponse:
    """The RMS under ``dist`` (module docstring): the closed loop with the noise entering at
    the law's measurements, its stationary covariance from the discrete Lyapunov equation, and
    the constant bias's steady state at the plant input added in quadrature (the RMS of a
    constant is its size)."""
    Kcy, _, Kay, _ = cell.controller_matrices()
    r, n6 = cell.r, 6 * cell.r
    A = cell.closed_A()
    npl = cell.n_plant
    # measurement noise: y = C x + n (the wrench rows and the position rows)
    By = np.vstack([cell._Bd @ Kay, Kcy])
    var_y = np.zeros(cell.n_outputs)
    var_y[:n6] = np.tile([dist.force_std**2] * 3 + [dist.moment_std**2] * 3, r)
    cov_x = np.zeros((n6, n6))
    if dist.encoder_resolution > 0.0:
        q2 = dist.encoder_resolution**2 / 12.0
        for i, Jb in enumerate(cell.cd.cell.tip_jacobian):
            cov_x[6 * i : 6 * i + 6, 6 * i : 6 * i + 6] = q2 * Jb @ Jb.T
    cov_y = np.diag(var_y)
    cov_y[n6 : 2 * n6, n6 : 2 * n6] = cov_x
    Q = By @ cov_y @ By.T
    Bd_full = np.r_[cell._Bd, np.zeros((A.shape[0] - npl, n6))]
    P = fl.stationary_covariance(A, Q)
    # the internal wrench: the springs' (true) wrenches, f_i − f_r (``internal_map``)
    n_aug = A.shape[0] - npl
    Cf = cell._C[:n6]
    D = internal_map(r)
    Ci = np.hstack([D @ Cf, np.zeros((D.shape[0], n_aug))])
    var = np.diag(Ci @ P @ Ci.T).reshape(r - 1, 6)
    # the object's pose: plant coordinates 6r … 6r + 6 (docs of cell_model)
    po = np.diag(P)[6 * r : 6 * r + 6]
    # the constant bias: the steady state x = (I − A)⁻¹ B_d d₀, added in quadrature
    if dist.bias:
        d0 = np.concatenate([X @ np.asarray(b) for X, b in zip(cell.cd.X, dist.bias, strict=True)])
        xs = np.linalg.solve(np.eye(A.shape[0]) - A, Bd_full @ d0)
        P = P + np.outer(xs, xs)  # for the contact row below
        if dist.path is None:  # held at home: the steady state
            var = var + ((D @ Cf @ xs[:npl]).reshape(r - 1, 6)) ** 2
            po = po + xs[6 * r : 6 * r + 6] ** 2
    ms = {
        "force": float(var[:, :3].sum()),
        "moment": float(var[:, 3:].sum()),
        "position": float(po[:3].sum()),
        "orientation": float(po[3:].sum()),
    }
    if dist.path is not None:  # the tracking term (the links' error from the start in it)
        tr = tracking.tracking_response(cell, dist.path, dist.sources)
        for g in ms:
            ms[g] += tr.expected(g) if dist.quantile is None else tr.quantile(g, dist.quantile)
    contact = 0.0
    if cell.environment:
        nb = 6 * (r + 1)
        ce = np.zeros(A.shape[0])
        lever_z = _lever_map(cell.contact_lever).T[2]  # the z displacement at O_e of x_o
        ce[6 * r : nb] = cell.op.k_env * lever_z
        ce[nb + 6 * r : 2 * nb] = cell.op.c_env * lever_z
        contact = math.sqrt(max(0.0, float(ce @ P @ ce)))
    return NoiseResponse(**{g: math.sqrt(max(0.0, v)) for g, v in ms.items()}, contact=contact)


__all__ = [
    "BrokenLoop",
    "broken_loops",
    "Channel",
    "Disturbances",
    "NoiseResponse",
    "SEARCH_THETA",
    "by_kind",
    "mass_weighting",
    "channel_margins",
    "channels",
    "joint_channels",
    "joint_map",
    "noise_rms",
]
