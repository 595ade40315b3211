"""The discrete-time loops of the law (7) on a compliant grasp with delay and a wrist filter.

One concept: each loop of the runtime's law — internal force, contact force, position — as a
sampled-data loop (period T = 7 ms, zero-order hold, the runtime's backward-Euler integral, a
wrist-wrench low-pass filter, samples of delay), its frequency response, margins, closed-loop
poles, noise transmission, and its stability region in (K_f, K_i, filter cutoff); and the
margins of the shipped gains, read from ``gains.GAINS`` (``CHOSEN``). numpy only.

Sampling and delay (what "d samples" means here)
    The controller samples at t_k and computes τ_k. A sample of the plant's output at t_k is taken
    just before the new command (``experiments.harness.run_cell``: the sensors at t_k see τ_{k−1}).
    ``latency`` d is the number of samples from a measurement to the first measurement that its
    torque affects:
        d = 1: τ_k held over [t_k, t_{k+1}) (today's ideal plant, no computation delay);
        d = 2: τ_k held over [t_{k+1}, t_{k+2}) (the realistic profile: one sample of
               computation/communication delay). The issue's "two samples of delay".
    In z the loop is  L(z) = C(z) F(z) · z^{−(d−1)} · G(z),  G the ZOH equivalent of the
    continuous plant, strictly proper (no feedthrough: a mass behind a spring–damper). So the
    realistic plant is ONE sample of pure delay z⁻¹ in front of the ZOH plant; relative to the
    measurement the command acts two samples later, and in the rigid (algebraic) limit
    G(z) → z⁻¹ the loop is z^{−d} exactly: d = 1 gives the runtime's
    z² + (K_f + K_i T − 1) z − K_f (``rigid_characteristic``, tested), d = 2 gives
    z³ − z² + (K_f + K_i T) z − K_f.

Controller pieces, as the runtime computes them (runtime_c/src/runtime_law.c)
    - Integral: backward Euler, I_k = I_{k−1} + e_k T (the current error is included), so the
      force term K_f e_k + K_i I_k is  K_f + K_i T z/(z − 1).  Anti-windup (not in the linear
      analysis): the update is skipped in a step whose PREVIOUS output saturated, and I is
      clamped to ±integral_max.
    - Wrist filter on the measured wrench, before e_h: first-order IIR
      y_k = y_{k−1} + a (x_k − y_{k−1}), a = 1 − exp(−2π f_c T), i.e. a z/(z − (1 − a)); order 2
      cascades two such sections (``low_pass``); any other filter can be passed as a discrete
      transfer function (``Filter``).
    - K_v e_u, K_d ė: velocity from the encoders, exact ("exact") or the backward difference of
      the sampled position followed by the first-order low-pass of time constant
      ``velocity_tau`` ("difference"; default the realistic profile's 5 ms,
      ``profile.Encoders``: y_k = y_{k−1} + α (x_k − y_{k−1}), α = T/(T + τ); τ = 0: the bare
      difference). The low-pass adds about τ of lag: at the position loop's crossover
      (≈ 42 rad/s) 5 ms is 12° of phase, so leaving it out overstates the position margins.

The loops (linear, about a state; assumptions stated in each builder)
    internal  (``internal_loop``): per hand, its task-space inertia Λ_h = (J D⁻¹ Jᵀ)⁻¹ (rotor
        inertia included; 6×6 at the hand origin) on the 6D grasp spring K = diag(k_t I, k_r I)
        with modal damping ratio ζ, the object fixed (internal motions are antisymmetric: the
        two hands' spring forces on the object cancel). τ_p does not act (S_i = 0, Ψ zeroes the
        internal rows of its acceleration; the object pose estimated as the mean of the hand
        tips does not see the antisymmetric motion), τ_m = L cancels the modelled bias (it is
        no feedback). The command x_r reaches the hands as ±x_r/2 and f_r = f_b1 − f_b2, so
        each generalised mode j of (K, Λ_h) is the SISO loop
            p_j(s) = (2 ζ ω_j s + ω_j²)/(s² + 2 ζ ω_j s + ω_j²)   (unit static gain),
        exactly for one hand when the force and moment gains are equal (C(z) commutes with
        the modes). At the home state of dual_puma560_rod ω_j = 158 … 485 rad/s
        (ω T = 1.1 … 3.4: the stiffest mode lies above Nyquist, π/T = 449 rad/s, and aliases).
        The two arms' mode shapes differ by their bases' 180° turn; ``internal_mimo`` checks
        the coupled 12-DOF loop of both hands (poles, noise) without that assumption (r = 2).
        For r arms the internal command reaches the hands through V and f_r,i = f_bi − f_br
        (docs/model.md#grasp-matrices): again unit static gain per mode; the loops of any
        ``cell`` (``cell_inertia(system)``) are those of every hand's modes (``hand_modes``).
    contact (``contact_loop``): along the pushing direction, the hands' lumped mass M_h
        (Σ of the tip inertias Λ_b,zz at O_a), grasp springs r k_t (r c), the object m_o (the
        plant's: +20 %), the scale k_e, c_e. Measured force: the grasp springs' force (the
        sensor map's f_a − M_a ṡ_d − N_a; the difference m_o (a − a_d) is the object's
        inertial force). K_v acts on the hands' velocity (u_c is estimated from the hands).
        Margins are at the plant input (the one command where the force and K_v paths sum).
    position (``position_loop``): per principal direction, the same two-mass chain (hands,
        grasp spring, object), no environment; τ_p = M_model (K_p e + K_d ė) with M_model the
        controller's (object as described), the plant heavier (object +20 %): the loop gain is
        M_model/M_plant < 1. Position and velocity are the hands' (encoders).

Margins: GM at the crossings of the negative real axis (the smallest 1/|L| there), PM at the
unit-gain crossings (the smallest), on a dense grid of ω ∈ (0, π/T]; stability from the
closed-loop poles (spectral radius < 1). Noise: white wrist noise of σ per component (per
hand) through the filter and loop to the TRUE force, RMS = σ ‖T_n‖₂ (discrete Lyapunov).

Results (``python -m generator.simulation.control.force_loop`` writes results/gains/: margins.md,
margins.json, region.png; tests/test_force_loop.py pins the claims)
    - Today's gains (K_i T = 1.4 internal, K_p = 4900) are unstable on the compliant grasp at
      d = 2: the grasp modes ω T = 1.1 … 3.4 sit where z^{−2} and the ZOH have turned the
      phase by ≥ 180°, and their resonance (1/2ζ = 14 dB) lifts |L| above 1 there.
    - Internal region (ζ 0.1): K_i,max ≈ 21 (no filter), 109 (10 Hz), 178 s⁻¹ (5 Hz) at
      K_f = 0.1, d = 2; K_f above ≈ 0.2 (no filter) / 0.5 (10 Hz) is unstable at any K_i. The
      boundary is NOT monotone in the delay for these resonant modes (at 5-10 Hz, d = 2 allows
      more than d = 1 or 3: the delay's phase lands the resonances on the stable side); the
      margins, not the bare region, are the design criterion, and CHOSEN is stable at d = 1…3.
    - Contact region: K_i,max(K_f = 0.3) ≈ 71 s⁻¹ at 10 Hz, d = 2, shrinking with each sample
      of delay and with a lower cutoff (K_v = 1500 N s/m damps the hands on the scale spring,
      ω ≈ 23 rad/s, ζ 0.11 without it).
    - CHOSEN at d = 2, ζ 0.1 (worst over modes / directions, velocity by difference and the
      5 ms low-pass): internal GM 9.1 dB, PM 64°; contact 22 dB, 88°; position 7.0 dB, 33°
      (without the low-pass the position loop would show 8.6 dB, 43°). Wrist noise σ 0.5 N /
      0.05 N m gives 0.45 N and 0.092 N m RMS of the true internal force / moment.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ...description.system import SystemDescription, load_system
from ...reference import ArmReference
from ..plant.profile import REALISTIC_VELOCITY_FILTER
from .gains import GAINS

T_S = 0.007
"""Sample period of the runtime, s."""
GRASP_KT = 1.0e6
"""Default grasp translational stiffness k_t (N/m), the realistic profile's."""
GRASP_KR = 1.0e4
"""Default grasp rotational stiffness k_r (N m/rad)."""
GRASP_ZETA = 0.1
"""Default grasp damping ratio (applied per generalised mode)."""
SCALE_K = 2.0e4
SCALE_C = 200.0
OBJECT_MASS_FACTOR = 1.2
"""The realistic plant's object mass relative to the description."""
NOISE_FORCE = 0.5
"""Wrist force noise σ (N, per component and hand)."""
NOISE_MOMENT = 0.05
"""Wrist moment noise σ (N m)."""
GM_MIN_DB = 6.0
PM_MIN_DEG = 45.0
"""The issue's margins for the force loops (internal, contact)."""
VELOCITY_TAU = REALISTIC_VELOCITY_FILTER
"""s: the default time constant of the velocity estimate's low-pass (the realistic profile's)."""
POSITION_PM_MIN_DEG = 30.0
"""The position loop's phase margin floor: traded for friction rejection (see the tests)."""


# --------------------------------------------------------------------------------------------
# Discrete state space (small, dense, numpy)


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a degree-18 Taylor series (small M)."""
    M = np.asarray(M, dtype=float)
    norm = np.linalg.norm(M, 1)
    s = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    A = M / (2.0**s)
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for k in range(1, 19):
        term = term @ A / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


@dataclass
class SS:
    """x⁺ = A x + B u, y = C x + D u (discrete, period T_S)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self):
        self.A = np.atleast_2d(np.asarray(self.A, dtype=float))
        self.D = np.atleast_2d(np.asarray(self.D, dtype=float))
        n = self.A.shape[0] if self.A.size else 0
        p, m = self.D.shape
        self.A = self.A.reshape(n, n)
        self.B = np.asarray(self.B, dtype=float).reshape(n, m)
        self.C = np.asarray(self.C, dtype=float).reshape(p, n)

    @classmethod
    def gain(cls, g) -> SS:
        g = np.atleast_2d(np.asarray(g, dtype=float))
        return cls(np.zeros((0, 0)), np.zeros((0, g.shape[1])), np.zeros((g.shape[0], 0)), g)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def then(self, other: SS) -> SS:
        """``other`` after ``self`` (series: u → self → other → y)."""
        n1, n2 = self.n, other.n
        A = np.block([[self.A, np.zeros((n1, n2))], [other.B @ self.C, other.A]])
        B = np.vstack([self.B, other.B @ self.D])
        C = np.hstack([other.D @ self.C, other.C])
        return SS(A, B, C, other.D @ self.D)

    def freq(self, theta: np.ndarray) -> np.ndarray:
        """Frequency response at z = e^{jθ} (θ = ωT), shape (len(theta), p, m)."""
        z = np.exp(1j * np.asarray(theta, dtype=float))
        if self.n == 0:
            return np.broadcast_to(self.D, (len(z),) + self.D.shape).astype(complex)
        M = z[:, None, None] * np.eye(self.n)[None] - self.A[None]
        X = np.linalg.solve(M, np.broadcast_to(self.B, (len(z),) + self.B.shape))
        return self.C[None] @ X + self.D[None]


def stack_inputs(parts: Sequence[SS]) -> SS:
    """Σ_j parts_j(u_j): block-diagonal states, inputs side by side, outputs summed."""
    n = sum(p.n for p in parts)
    A = np.zeros((n, n))
    B = np.zeros((n, sum(p.D.shape[1] for p in parts)))
    C = np.zeros((parts[0].D.shape[0], n))
    D = np.hstack([p.D for p in parts])
    i = j = 0
    for p in parts:
        A[i : i + p.n, i : i + p.n] = p.A
        B[i : i + p.n, j : j + p.D.shape[1]] = p.B
        C[:, i : i + p.n] = p.C
        i += p.n
        j += p.D.shape[1]
    return SS(A, B, C, D)


def zoh(A: np.ndarray, B: np.ndarray, C: np.ndarray, T: float = T_S) -> SS:
    """Exact zero-order-hold discretisation of ẋ = A x + B u, y = C x (no feedthrough)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * T)
    return SS(E[:n, :n], E[:n, n:], C, np.zeros((C.shape[0], m)))


def delay(samples: int, width: int = 1) -> SS:
    """z^{−samples} on ``width`` channels."""
    if samples <= 0:
        return SS.gain(np.eye(width))
    n = samples * width
    A = np.zeros((n, n))
    A[width:, :-width] = np.eye(n - width)
    B = np.zeros((n, width))
    B[:width] = np.eye(width)
    C = np.zeros((width, n))
    C[:, -width:] = np.eye(width)
    return SS(A, B, C, np.zeros((width, width)))


def pid_force(kf: float, ki: float, T: float = T_S) -> SS:
    """The runtime's K_f e_k + K_i I_k, I_k = I_{k−1} + T e_k: K_f + K_i T z/(z − 1). Without
    integral action (K_i = 0) the integrator's pole is neither controlled nor seen, so it is
    left out rather than counted as a marginal pole at z = 1."""
    if ki == 0.0:
        return SS(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[kf]])
    return SS([[1.0]], [[T]], [[ki]], [[kf + ki * T]])


def backward_difference(T: float = T_S) -> SS:
    """(x_k − x_{k−1})/T."""
    return SS([[0.0]], [[1.0]], [[-1.0 / T]], [[1.0 / T]])


@dataclass(frozen=True)
class Filter:
    """A discrete SISO filter b(z⁻¹)/a(z⁻¹) (a[0] = 1), e.g. the runtime's wrist filter."""

    b: tuple
    a: tuple
    label: str = ""

    def ss(self) -> SS:
        b = np.asarray(self.b, dtype=float)
        a = np.asarray(self.a, dtype=float)
        n = max(len(a), len(b)) - 1
        b = np.r_[b, np.zeros(n + 1 - len(b))] / a[0]
        a = np.r_[a, np.zeros(n + 1 - len(a))] / a[0]
        if n == 0:
            return SS.gain([[b[0]]])
        A = np.zeros((n, n))
        A[0, :] = -a[1:]
        A[1:, :-1] = np.eye(n - 1)
        B = np.zeros((n, 1))
        B[0, 0] = 1.0
        C = (b[1:] - b[0] * a[1:]).reshape(1, n)
        return SS(A, B, C, [[b[0]]])


def low_pass(cutoff_hz: float | None, order: int = 1, T: float = T_S) -> Filter:
    """``order`` cascaded sections y_k = y_{k−1} + a (x_k − y_{k−1}), a = 1 − exp(−2π f_c T)
    (None or inf: no filter)."""
    if cutoff_hz is None or not math.isfinite(cutoff_hz):
        return Filter((1.0,), (1.0,), "none")
    a = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * T)
    b, den = np.array([1.0]), np.array([1.0])
    for _ in range(order):
        b = np.convolve(b, [a])
        den = np.convolve(den, [1.0, -(1.0 - a)])
    return Filter(tuple(b), tuple(den), f"{order}x first-order {cutoff_hz:g} Hz")


# --------------------------------------------------------------------------------------------
# A sampled loop: plant (1 input), measured outputs, controller per output, latency


@dataclass
class Loop:
    """u = w − z^{−(d−1)} Σ_j K_j(z) (y_j + n_j), y = G(z) u, G the ZOH plant.

    plant: SS (1 input; its first len(controllers) outputs are measured, any further rows are
    performance outputs, e.g. the true contact force); controllers: SS per measured output
    (filter, PI, difference, gains, already in series); latency d (≥ 1)."""

    plant: SS
    controllers: list
    latency: int = 2
    label: str = ""
    outputs: tuple = ()
    T: float = T_S
    """The sample period (s) its plant and controllers were discretised at."""

    def controller(self) -> SS:
        return stack_inputs(self.controllers).then(delay(self.latency - 1))

    def loop_response(self, theta: np.ndarray) -> np.ndarray:
        """L(e^{jθ}) at the plant input (negative feedback: closed loop 1 + L)."""
        p = len(self.controllers)
        G = self.plant.freq(theta)[:, :p, 0]
        K = self.controller().freq(theta)[:, 0, :]
        return np.sum(K * G, axis=1)

    def closed(self) -> SS:
        """Closed loop with inputs [w (plant input), n_1..n_p (sensor noise)] and outputs
        [all plant outputs; u]."""
        G, K = self.plant, self.controller()
        p = len(self.controllers)
        Cm = G.C[:p]
        nK = K.n
        A = np.block([[G.A - G.B @ K.D @ Cm, -G.B @ K.C], [K.B @ Cm, K.A]])
        B = np.block([[G.B, -G.B @ K.D], [np.zeros((nK, 1)), K.B]])
        C = np.block([[G.C, np.zeros((G.C.shape[0], nK))], [-K.D @ Cm, -K.C]])
        D = np.block([[np.zeros((G.C.shape[0], 1 + p))], [np.ones((1, 1)), -K.D]])
        return SS(A, B, C, D)

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.closed().A)

    def radius(self) -> float:
        return float(np.max(np.abs(self.poles())))

    def stable(self) -> bool:
        return self.radius() < 1.0 - 1e-9


def h2(sys: SS, out: int, inp: int) -> float:
    """‖y_out / u_inp‖₂ of a stable discrete system (sqrt of Σ_k h_k²)."""
    A, b = sys.A, sys.B[:, [inp]]
    c, d = sys.C[[out]], sys.D[out, inp]
    P = b @ b.T  # Smith's doubling for P = A P Aᵀ + b bᵀ
    Ak = A.copy()
    for _ in range(60):
        P = P + Ak @ P @ Ak.T
        Ak = Ak @ Ak
        if np.max(np.abs(Ak)) < 1e-16:
            break
    return float(math.sqrt(max(float(c @ P @ c.T) + d * d, 0.0)))


@dataclass(frozen=True)
class Margins:
    gm_db: float
    """Gain margin (dB): the smallest |20 log10 |L|| where L crosses the negative real axis
    (the nearest critical gain factor, up or down: conservative for conditionally stable
    loops)."""
    pm_deg: float
    """Phase margin (deg): the smallest angular distance of L from −1 over the unit-gain
    crossings (with ``radius``: a stable loop keeps that much phase)."""
    w_pc: float
    """Frequency of the limiting phase crossing (rad/s)."""
    w_gc: float
    """Frequency of the limiting gain crossing (rad/s)."""
    radius: float
    """Closed-loop spectral radius."""

    @property
    def stable(self) -> bool:
        return self.radius < 1.0 - 1e-9

    def meets(self, gm_db: float = GM_MIN_DB, pm_deg: float = PM_MIN_DEG) -> bool:
        return self.stable and self.gm_db >= gm_db and self.pm_deg >= pm_deg


THETA = np.unique(np.r_[np.geomspace(1e-4, math.pi, 6000), np.linspace(1e-3, math.pi, 6000)])


def margins(loop: Loop, theta: np.ndarray = THETA) -> Margins:
    """GM, PM, their frequencies and the closed-loop spectral radius of ``loop``."""
    L = loop.loop_response(theta)
    re, im = L.real, L.imag
    gm, w_pc = math.inf, math.nan
    s = np.nonzero(np.sign(im[:-1]) != np.sign(im[1:]))[0]
    cross = []
    for i in s:
        f = im[i] / (im[i] - im[i + 1])
        cross.append((re[i] + f * (re[i + 1] - re[i]), theta[i] + f * (theta[i + 1] - theta[i])))
    if abs(im[-1]) < 1e-9 * max(1.0, abs(re[-1])):  # a crossing at Nyquist (z = −1)
        cross.append((re[-1], theta[-1]))
    for x, th in cross:
        if x < 0:  # critical gain 1/|x|: GM is the distance to the nearest, up or down
            g = abs(20.0 * math.log10(-x))
            if g < gm:
                gm, w_pc = g, th / loop.T
    mag = np.abs(L)
    pm, w_gc = math.inf, math.nan
    s = np.nonzero(np.sign(mag[:-1] - 1.0) != np.sign(mag[1:] - 1.0))[0]
    for i in s:
        f = (mag[i] - 1.0) / (mag[i] - mag[i + 1])
        Lc = L[i] + f * (L[i + 1] - L[i])
        p = 180.0 - abs(math.degrees(np.angle(Lc)))  # angular distance of L from −1
        if p < pm:
            pm, w_gc = p, (theta[i] + f * (theta[i + 1] - theta[i])) / loop.T
    return Margins(gm, pm, w_pc, w_gc, loop.radius())


def worst(ms: Sequence[Margins]) -> Margins:
    """The smallest GM and PM (and largest radius) over several loops."""
    g = min(ms, key=lambda m: m.gm_db)
    p = min(ms, key=lambda m: m.pm_deg)
    return Margins(g.gm_db, p.pm_deg, g.w_pc, p.w_gc, max(m.radius for m in ms))


# --------------------------------------------------------------------------------------------
# The system's inertias at a state


@dataclass(frozen=True)
class CellInertia:
    """Task-space inertias of the cell at one state (SI units, world axes)."""

    hand: tuple
    """Per arm: Λ_h (6, 6) at the hand origin, [v; ω]."""
    tip: tuple
    """Per arm: Λ_b (6, 6) at O_a (the stick tip), [v; ω]."""
    lever: tuple
    """Per arm: l (3,), hand origin → O_a, world."""
    object_mass: float
    object_inertia: np.ndarray
    tip_jacobian: tuple = ()
    """Per arm: J_b (6, n), the tip's twist at O_a from θ̇ (world axes)."""
    mass_matrix: tuple = ()
    """Per arm: D (n, n) at home (rotor inertia included when ``rotors``)."""


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def damped_mass(cell: CellInertia) -> float:
    """M = Σ_i Λ_b,i,zz + m_a (kg): what a contact damping K_v pushes along world z (the hands'
    tip inertias at O_a and the object)."""
    return float(sum(L[2, 2] for L in cell.tip)) + float(cell.object_mass)


def cell_inertia(
    system: str | SystemDescription = "dual_puma560_rod", rotors: bool = True
) -> CellInertia:
    """Λ = (J D⁻¹ Jᵀ)⁻¹ of each arm at its home configuration (Pinocchio, rotor inertia in D);
    ``system`` a preset name or file (cached) or a description."""
    if isinstance(system, SystemDescription):
        return _cell_inertia(system, rotors)
    return _named_cell_inertia(str(system), rotors)


@lru_cache(maxsize=8)
def _named_cell_inertia(name: str, rotors: bool) -> CellInertia:
    return _cell_inertia(load_system(name), rotors)


def _cell_inertia(system: SystemDescription, rotors: bool) -> CellInertia:
    hands, tips, levers, jacobians, masses = [], [], [], [], []
    for m in system.arms:
        ref = ArmReference(m.arm, rotors=rotors)
        T = m.base @ ref.fk(m.home)
        Rb = m.base[:3, :3]
        J = ref.jacobian(m.home)
        J = np.vstack([Rb @ J[:3], Rb @ J[3:]])
        Dm = ref.mass_matrix(m.home)
        hands.append(np.linalg.inv(J @ np.linalg.solve(Dm, J.T)))
        l = T[:3, :3] @ m.grasp[:3, 3]
        P = np.eye(6)
        P[:3, 3:] = -_skew(l)
        Jb = P @ J
        tips.append(np.linalg.inv(Jb @ np.linalg.solve(Dm, Jb.T)))
        levers.append(l)
        jacobians.append(Jb)
        masses.append(Dm)
    return CellInertia(
        tuple(hands),
        tuple(tips),
        tuple(levers),
        float(system.object.mass),
        np.diag(np.asarray(system.object.inertia, dtype=float))
        if np.ndim(system.object.inertia) == 1
        else np.asarray(system.object.inertia),
        tuple(jacobians),
        tuple(masses),
    )


def grasp_modes(
    kt: float = GRASP_KT, kr: float = GRASP_KR, hand: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(ω (6,), Φ (6, 6)): the generalised modes K φ = ω² Λ_h φ of a hand on its grasp spring
    (object fixed), Φ mass-normalised (Φᵀ Λ Φ = I)."""
    if hand is None:
        hand = cell_inertia().hand[0]
    K = np.diag([kt] * 3 + [kr] * 3)
    Lc = np.linalg.cholesky(hand)
    Li = np.linalg.inv(Lc)
    w2, U = np.linalg.eigh(Li @ K @ Li.T)
    return np.sqrt(w2), Li.T @ U


def block_mass_ranges(hand: np.ndarray | None = None) -> dict:
    """Eigenvalues of Λ_h's translational and rotational 3×3 blocks and the ω = √(k/m) they
    give with the default stiffnesses (the brief's per-direction estimate)."""
    if hand is None:
        hand = cell_inertia().hand[0]
    mt = np.linalg.eigvalsh(hand[:3, :3])
    mr = np.linalg.eigvalsh(hand[3:, 3:])
    return {"m_t": mt, "m_r": mr, "w_t": np.sqrt(GRASP_KT / mt), "w_r": np.sqrt(GRASP_KR / mr)}


# --------------------------------------------------------------------------------------------
# Loop builders


def _force_controller(kf, ki, filt: Filter | None, T: float = T_S) -> SS:
    f = (filt or low_pass(None)).ss()
    return f.then(pid_force(kf, ki, T))


def mode_plant(omega: float, zeta: float = GRASP_ZETA, T: float = T_S) -> SS:
    """ZOH of p(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²): unit mass on the mode's spring–damper,
    input the force, output the spring–damper force."""
    A = np.array([[0.0, 1.0], [-(omega**2), -2 * zeta * omega]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[omega**2, 2 * zeta * omega]])
    return zoh(A, B, C, T)


def internal_loop(
    kf: float,
    ki: float,
    filt: Filter | None = None,
    omega: float = 200.0,
    zeta: float = GRASP_ZETA,
    latency: int = 2,
    T: float = T_S,
) -> Loop:
    """One generalised grasp mode's internal-force loop (see the module docstring); ``filt``
    must be discretised at the same T."""
    return Loop(
        mode_plant(omega, zeta, T),
        [_force_controller(kf, ki, filt, T)],
        latency,
        f"internal ω={omega:.0f}",
        T=T,
    )


def hand_modes(
    cell: CellInertia | None = None, kt: float = GRASP_KT, kr: float = GRASP_KR
) -> np.ndarray:
    """The grasp modes ω (rad/s) of every hand of ``cell`` (default the dual PUMA), sorted
    (six per hand; equal hands give each value r times)."""
    cell = cell or cell_inertia()
    return np.sort(np.concatenate([grasp_modes(kt, kr, hand)[0] for hand in cell.hand]))


def internal_loops(
    kf, ki, filt=None, zeta=GRASP_ZETA, latency=2, kt=GRASP_KT, kr=GRASP_KR, cell=None
) -> list[Loop]:
    """The loops of the grasp modes at the home state (every hand's, ``hand_modes``; the dual
    PUMA's first hand when ``cell`` is None)."""
    w = grasp_modes(kt, kr)[0] if cell is None else np.unique(hand_modes(cell, kt, kr))
    return [internal_loop(kf, ki, filt, float(x), zeta, latency) for x in w]


def rigid_characteristic(kf: float, ki: float, latency: int = 1, T: float = T_S) -> np.ndarray:
    """Coefficients (highest power first) of the rigid-grasp loop's characteristic polynomial:
    z^{d−1} (z − 1) z + (K_f + K_i T) z − K_f  (d = 1: z² + (K_f + K_i T − 1) z − K_f)."""
    lhs = np.polymul([1.0, -1.0], [1.0] + [0.0] * latency)  # (z − 1) z^d
    rhs = np.array([kf + ki * T, -kf])
    out = lhs.copy()
    out[-2:] += rhs
    return out


def rigid_loop(kf: float, ki: float, latency: int = 1) -> Loop:
    """The algebraic (rigid-grasp) plant: the ZOH of a unit static gain sampled before the
    switch, i.e. G(z) = z⁻¹."""
    return Loop(SS([[0.0]], [[1.0]], [[1.0]], [[0.0]]), [pid_force(kf, ki)], latency, "rigid")


def internal_mimo(
    kf: tuple,
    ki: tuple,
    filt: Filter | None = None,
    zeta: float = GRASP_ZETA,
    latency: int = 2,
    kt: float = GRASP_KT,
    kr: float = GRASP_KR,
    cell: CellInertia | None = None,
) -> SS:
    """The coupled internal loop of both hands (r = 2), object fixed, as one closed loop.

    Hand i (hand-origin coordinates x_i, 6): Λ_i ẍ_i = u_i − K x_i − C_i ẋ_i (C_i modal, ζ);
    its wrench on the object at O_a f_bi = D_i (K x_i + C_i ẋ_i), D_i = [[I, 0], [[l_i]×, I]];
    u_1 = D_1ᵀ x_r/2, u_2 = −D_2ᵀ x_r/2 (τ = J_biᵀ (±x_r/2)); measured f_r = f_b1 − f_b2 + n;
    x_r = −z^{−(d−1)} diag(c_t I3, c_r I3)(f_r + n) per component (kf, ki = (force, moment)).
    Returns the closed loop: inputs n (6), outputs the true f_r (6)."""
    cell = cell or cell_inertia()
    K = np.diag([kt] * 3 + [kr] * 3)
    blocks = []
    for Lam, l in zip(cell.hand[:2], cell.lever[:2], strict=True):
        w, Phi = grasp_modes(kt, kr, Lam)
        Pinv = np.linalg.inv(Phi)
        Cd = Pinv.T @ np.diag(2 * zeta * w) @ Pinv
        Dl = np.eye(6)
        Dl[3:, :3] = _skew(l)
        Mi = np.linalg.inv(Lam)
        A = np.block([[np.zeros((6, 6)), np.eye(6)], [-Mi @ K, -Mi @ Cd]])
        blocks.append((A, Mi, Dl, Cd))
    A = np.zeros((24, 24))
    B = np.zeros((24, 6))
    Cm = np.zeros((6, 24))
    for i, (Ai, Mi, Dl, Cd) in enumerate(blocks):
        sgn = 1.0 if i == 0 else -1.0
        A[12 * i : 12 * i + 12, 12 * i : 12 * i + 12] = Ai
        B[12 * i + 6 : 12 * i + 12] = Mi @ Dl.T * (0.5 * sgn)
        Cm[:, 12 * i : 12 * i + 12] = sgn * Dl @ np.hstack([K, Cd])
    G = zoh(A, B, Cm)
    parts = []
    for c in range(6):
        blk = 0 if c < 3 else 1
        parts.append(_force_controller(kf[blk], ki[blk], filt))
    Kc = _diag_ss(parts).then(delay(latency - 1, 6))
    nK = Kc.n
    Acl = np.block([[G.A - G.B @ Kc.D @ G.C, -G.B @ Kc.C], [Kc.B @ G.C, Kc.A]])
    Bcl = np.vstack([-G.B @ Kc.D, Kc.B])
    Ccl = np.hstack([G.C, np.zeros((6, nK))])
    return SS(Acl, Bcl, Ccl, np.zeros((6, 6)))


def _diag_ss(parts: Sequence[SS]) -> SS:
    n = sum(p.n for p in parts)
    m = len(parts)
    A = np.zeros((n, n))
    B = np.zeros((n, m))
    C = np.zeros((m, n))
    D = np.zeros((m, m))
    i = 0
    for k, p in enumerate(parts):
        A[i : i + p.n, i : i + p.n] = p.A
        B[i : i + p.n, k] = p.B[:, 0]
        C[k, i : i + p.n] = p.C[0]
        D[k, k] = p.D[0, 0]
        i += p.n
    return SS(A, B, C, D)


def stationary_covariance(A: np.ndarray, Q: np.ndarray, tol: float = 1e-13) -> np.ndarray:
    """P = A P Aᵀ + Q (ρ(A) < 1) by doubling, P = Σ_k A^k Q A^kᵀ summed 2^m terms at a time:
    stays positive semidefinite where the bilinear solver loses it on a loop with poles
    near z = 1 (a 1 ms period)."""
    P, Ak = Q.copy(), A.copy()
    for _ in range(64):
        P_next = P + Ak @ P @ Ak.T
        Ak = Ak @ Ak
        if np.max(np.abs(P_next - P)) <= tol * max(1e-300, float(np.max(np.abs(P_next)))):
            return P_next
        P = P_next
    raise ValueError("the covariance did not converge: the closed loop is not stable")


def internal_noise_rms(
    kf: tuple,
    ki: tuple,
    filt: Filter | None = None,
    zeta=GRASP_ZETA,
    latency=2,
    sigma_f: float = NOISE_FORCE,
    sigma_m: float = NOISE_MOMENT,
) -> tuple[float, float]:
    """(force, moment) RMS of the TRUE internal wrench's 3-block norms under white wrist noise
    (σ_f, σ_m per component per hand; referred to O_a: f_r's noise covariance is
    Σ_i D_i diag(σ_f², σ_m²) D_iᵀ), through the coupled loop ``internal_mimo``."""
    cell = cell_inertia()
    sys = internal_mimo(kf, ki, filt, zeta, latency, cell=cell)
    if np.max(np.abs(np.linalg.eigvals(sys.A))) >= 1.0:
        return math.inf, math.inf
    S = np.zeros((6, 6))
    for l in cell.lever[:2]:
        Dl = np.eye(6)
        Dl[3:, :3] = _skew(l)
        S += Dl @ np.diag([sigma_f**2] * 3 + [sigma_m**2] * 3) @ Dl.T
    B = sys.B @ np.linalg.cholesky(S)
    cov = sys.C @ stationary_covariance(sys.A, B @ B.T) @ sys.C.T
    d = np.diag(cov)
    return float(math.sqrt(d[:3].sum())), float(math.sqrt(d[3:].sum()))


def two_mass_dynamics(
    m_hands: float,
    m_object: float,
    k: float,
    c: float,
    k_env: float = 0.0,
    c_env: float = 0.0,
    b_hands: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the hands (mass m_hands, friction b_hands) on the grasp springs (k, c)
    holding the object (m_object), which an environment (k_env, c_env) may push on; input the
    force on the hands, state [x_h, v_h, x_o, v_o]."""
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k / m_hands, -(c + b_hands) / m_hands, k / m_hands, c / m_hands],
            [0.0, 0.0, 0.0, 1.0],
            [k / m_object, c / m_object, -(k + k_env) / m_object, -(c + c_env) / m_object],
        ]
    )
    return A, np.array([[0.0], [1.0 / m_hands], [0.0], [0.0]])


def two_mass_plant(
    m_hands: float,
    m_object: float,
    k: float,
    c: float,
    k_env: float = 0.0,
    c_env: float = 0.0,
    T: float = T_S,
) -> SS:
    """ZOH of ``two_mass_dynamics`` (no friction); outputs [grasp force, hands' velocity,
    hands' position, environment force]."""
    A, B = two_mass_dynamics(m_hands, m_object, k, c, k_env, c_env)
    C = np.array([[k, c, -k, -c], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, k_env, c_env]])
    return zoh(A, B, C, T)


def contact_masses(
    factor_object: float = OBJECT_MASS_FACTOR, cell: CellInertia | None = None
) -> tuple[float, float]:
    """(M_h, m_o) along world z: Σ of the tips' Λ_b,zz at O_a, and the plant's object mass."""
    cell = cell or cell_inertia()
    return float(sum(L[2, 2] for L in cell.tip)), cell.object_mass * factor_object


def contact_loop(
    kf: float,
    ki: float,
    kv: float,
    filt: Filter | None = None,
    latency: int = 2,
    velocity: str = "difference",
    kt: float = GRASP_KT,
    zeta: float = GRASP_ZETA,
    k_env: float = SCALE_K,
    c_env: float = SCALE_C,
    mass_hands: float | None = None,
    factor_object: float = OBJECT_MASS_FACTOR,
    cell: CellInertia | None = None,
    velocity_tau: float = VELOCITY_TAU,
    T: float = T_S,
) -> Loop:
    """The press along z (see the module docstring; r hands in parallel on r grasp springs).
    Plant outputs: [measured grasp force, velocity source (``_measured``)], then [grasp force,
    hands' velocity, hands' position, true contact force] (performance)."""
    cell = cell or cell_inertia()
    Mh, mo = contact_masses(factor_object, cell)
    if mass_hands is not None:
        Mh = mass_hands
    k = len(cell.tip) * kt
    mu = Mh * mo / (Mh + mo)
    c = 2 * zeta * math.sqrt(k * mu)
    G = two_mass_plant(Mh, mo, k, c, k_env, c_env, T)
    return Loop(
        _measured(G, [0], velocity),
        [_force_controller(kf, ki, filt, T), _velocity_gain(kv, velocity, velocity_tau, T)],
        latency,
        "contact",
        T=T,
    )


def _measured(G: SS, first: list, velocity: str) -> SS:
    """G with its outputs reordered: ``first``, then the velocity source (the hands' velocity
    for "exact", their position for "difference"), then every output (performance)."""
    src = 1 if velocity == "exact" else 2
    rows = list(first) + [src] + list(range(G.C.shape[0]))
    return SS(G.A, G.B, G.C[rows], G.D[rows])


def velocity_low_pass(tau: float, T: float = T_S) -> Filter:
    """The encoders' velocity low-pass y_k = y_{k−1} + α (x_k − y_{k−1}), α = T/(T + τ)
    (``profile.EncoderReader``; the section of ``low_pass`` with the backward-Euler α); τ = 0:
    identity."""
    if tau < 0 or not math.isfinite(tau):
        raise ValueError(f"velocity_tau: a finite time constant >= 0 s, not {tau!r}")
    a = T / (T + tau)
    return Filter((a,), (1.0, a - 1.0), f"first-order τ {tau * 1e3:g} ms")


def _velocity_gain(gain: float, velocity: str, tau: float = VELOCITY_TAU, T: float = T_S) -> SS:
    if velocity == "exact":
        return SS.gain([[gain]])
    if velocity == "difference":
        return backward_difference(T).then(velocity_low_pass(tau, T).ss()).then(SS.gain([[gain]]))
    raise ValueError(f"velocity: 'exact' or 'difference', not {velocity!r}")


def position_loop(
    kp: float,
    kd: float,
    latency: int = 2,
    direction: str = "z",
    velocity: str = "exact",
    factor_object: float = OBJECT_MASS_FACTOR,
    kt: float = GRASP_KT,
    kr: float = GRASP_KR,
    zeta: float = GRASP_ZETA,
    link_factor: float = 1.0,
    cell: CellInertia | None = None,
    velocity_tau: float = VELOCITY_TAU,
    T: float = T_S,
) -> Loop:
    """The object pose PD in one principal direction ("x", "y", "z" translations; "rx", "ry",
    "rz" rotations about Σa's axes at O_a): τ_p = M_model (K_p e + K_d ė); the plant's object
    is ``factor_object`` heavier, its links ``link_factor``. The r grasp springs act in
    parallel: r k_t along a translation, Σ_i (k_r + k_t |e × l_i|²) about a rotation axis e."""
    cell = cell or cell_inertia()
    i = "x y z rx ry rz".split().index(direction)
    Mh = float(sum(L[i, i] for L in cell.tip))
    if i < 3:
        mo = cell.object_mass
        k = len(cell.tip) * kt
    else:
        mo = float(cell.object_inertia[i - 3, i - 3])
        e = np.eye(3)[i - 3]
        k = sum(kr + kt * float(np.sum(np.cross(e, lv) ** 2)) for lv in cell.lever)
    model = Mh + mo
    mh, mo_p = Mh * link_factor, mo * factor_object
    mu = mh * mo_p / (mh + mo_p)
    c = 2 * zeta * math.sqrt(k * mu)
    G = two_mass_plant(mh, mo_p, k, c, T=T)
    return Loop(
        _measured(G, [2], velocity),
        [SS.gain([[model * kp]]), _velocity_gain(model * kd, velocity, velocity_tau, T)],
        latency,
        f"position {direction}",
        T=T,
    )


# --------------------------------------------------------------------------------------------
# The chosen gains

FILTER_CUTOFF_HZ = GAINS["track"].filter_hz
"""The wrist-wrench filter cutoff of the shipped gains: the runtime's first-order IIR
(``f_h_cutoff`` on every component), the same filter in the internal and contact loops."""
FILTER_ORDER = 1

CHOSEN = {
    # internal wrench (S_i = 0): (force, moment) pairs
    "kf_internal": GAINS["track"].kf_internal,
    "ki_internal": GAINS["track"].ki_internal,
    # contact force along the Σe normal (press, surface): K_v on the hands' velocity
    "kf": GAINS["press"].kf,
    "ki": GAINS["press"].ki,
    "kv": GAINS["press"].kv,
    # object pose PD (Ψ directions); velocity by backward difference of the encoders
    "kp": GAINS["track"].kp,
    "kd": GAINS["track"].kd,
}
"""The shipped gains (``gains.GAINS``, the one place they are written) as analysed here:
the keys are ``gains.Gains`` fields. The design history: this analysis first proposed
K_p 300, K_d 35 and a contact PI (K_f 0.3, K_i 40, K_v 1500); on the simulated realistic cell
the contact integral and K_v ≥ 600 excited the hands-on-scale and grasp modes, and the joint
disturbance observer (not in these loops) allowed K_p 900, K_d 60."""


def chosen_loops(
    latency: int = 2,
    zeta: float = GRASP_ZETA,
    cutoff: float | None = None,
    velocity: str = "difference",
    factor_object: float = OBJECT_MASS_FACTOR,
    chosen: dict | None = None,
    cell: CellInertia | None = None,
    kt: float = GRASP_KT,
    kr: float = GRASP_KR,
    velocity_tau: float = VELOCITY_TAU,
    T: float = T_S,
) -> dict[str, list[Loop]]:
    """The loops of ``chosen`` (default ``CHOSEN``; a dict with its keys) on ``cell`` (default
    the dual PUMA's first hand): internal (the grasp modes × the force and the moment gains),
    contact, position (x, y, z, rx, ry, rz), sampled at period T."""
    c = CHOSEN if chosen is None else chosen
    filt = low_pass(FILTER_CUTOFF_HZ if cutoff is None else cutoff, FILTER_ORDER, T)
    w = grasp_modes(kt, kr)[0] if cell is None else np.unique(hand_modes(cell, kt, kr))
    internal = [
        internal_loop(kf, ki, filt, float(x), zeta, latency, T)
        for kf, ki in zip(c["kf_internal"], c["ki_internal"], strict=True)
        for x in w
    ]
    contact = [
        contact_loop(
            c["kf"][0],
            c["ki"][0],
            c["kv"][0],
            filt,
            latency,
            velocity,
            kt=kt,
            zeta=zeta,
            factor_object=factor_object,
            cell=cell,
            velocity_tau=velocity_tau,
            T=T,
        )
    ]
    position = [
        position_loop(
            c["kp"][i // 3],
            c["kd"][i // 3],
            latency,
            dd,
            velocity,
            factor_object,
            kt=kt,
            kr=kr,
            zeta=zeta,
            cell=cell,
            velocity_tau=velocity_tau,
            T=T,
        )
        for i, dd in enumerate("x y z rx ry rz".split())
    ]
    return {"internal": internal, "contact": contact, "position": position}


def chosen_margins(latency: int = 2, **kw) -> dict[str, Margins]:
    """Worst-case margins of each loop of ``CHOSEN``."""
    return {k: worst([margins(lp) for lp in v]) for k, v in chosen_loops(latency, **kw).items()}


def _velocity_label(velocity: str, tau: float = VELOCITY_TAU) -> str:
    if velocity == "difference" and tau > 0:
        return f"difference + {tau * 1e3:g} ms low-pass"
    return velocity


def margins_table(
    latencies: Sequence[int] = (1, 2, 3),
    zetas: Sequence[float] = (GRASP_ZETA,),
    velocities: Sequence[str] = ("difference", "exact"),
    markdown: bool = True,
    rows: list | None = None,
) -> str:
    """The margins of ``CHOSEN`` per loop, latency, grasp damping and velocity estimate, as a
    markdown table (``rows``, if a list, receives the rows as dicts)."""
    out = [
        "| loop | latency d | ζ | velocity | GM (dB) | PM (°) | ω_gc (rad/s) | ρ | meets |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for d in latencies:
        for z in zetas:
            for v in velocities:
                for name, m in chosen_margins(d, zeta=z, velocity=v).items():
                    if name == "internal" and v != velocities[0]:
                        continue  # no velocity in the internal loop
                    # the position loop's floor is its own (POSITION_PM_MIN_DEG), as in the rule
                    ok = m.meets(pm_deg=POSITION_PM_MIN_DEG if name == "position" else PM_MIN_DEG)
                    row = dict(
                        loop=name,
                        latency=d,
                        zeta=z,
                        velocity="—" if name == "internal" else _velocity_label(v),
                        gm_db=m.gm_db,
                        pm_deg=m.pm_deg,
                        w_gc=m.w_gc,
                        radius=m.radius,
                        meets=ok,
                    )
                    if rows is not None:
                        rows.append(row)
                    out.append(
                        f"| {name} | {d} | {z:g} | {row['velocity']} | {m.gm_db:.1f} | "
                        f"{m.pm_deg:.1f} | {m.w_gc:.1f} | {m.radius:.3f} | "
                        f"{'yes' if ok else 'no'} |"
                    )
    return "\n".join(out)


# --------------------------------------------------------------------------------------------
# Stability region in (K_f, K_i, filter cutoff)


def _internal_radius(kf, ki, filt, latency, zeta, w) -> float:
    return max(internal_loop(kf, ki, filt, float(x), zeta, latency).radius() for x in w)


def ki_limit(
    loop: str,
    kf: float,
    cutoff: float | None,
    latency: int = 2,
    zeta: float = GRASP_ZETA,
    kv: float | None = None,
    ki_max: float = 2000.0,
    order: int = FILTER_ORDER,
    velocity: str = "difference",
    tol: float = 0.01,
) -> float:
    """The boundary of the stability region: the largest K_i (s⁻¹) below which the loop is
    stable for every K_i in (0, K_i] (scanned, then bisected), at K_f, the filter cutoff and
    latency ("internal": all six grasp modes; "contact": K_v = ``CHOSEN``'s unless given).
    0 when even a small K_i is unstable."""
    filt = low_pass(cutoff, order)
    w, _ = grasp_modes()
    kv = CHOSEN["kv"][0] if kv is None else kv

    def stable(ki):
        if loop == "internal":
            return _internal_radius(kf, ki, filt, latency, zeta, w) < 1.0 - 1e-9
        return contact_loop(kf, ki, kv, filt, latency, velocity, zeta=zeta).stable()

    grid = np.geomspace(0.5, ki_max, 40)
    lo = 0.0
    for ki in grid:
        if not stable(ki):
            break
        lo = ki
    else:
        return ki_max
    if lo == 0.0:
        return 0.0
    hi = ki
    while hi - lo > tol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


@dataclass
class Region:
    """A stability region on a grid: stable[i, j, k] and meets[i, j, k] (GM ≥ 6 dB and
    PM ≥ 45°) at kf[i], ki[j], cutoff[k]; boundary[i, k] = ``ki_limit``."""

    loop: str
    latency: int
    kf: np.ndarray
    ki: np.ndarray
    cutoff: np.ndarray
    stable: np.ndarray
    meets: np.ndarray
    boundary: np.ndarray = field(default=None)


def stability_region(
    loop: str = "internal",
    latency: int = 2,
    kf=(0.0, 0.1, 0.3, 0.5),
    ki=(5, 10, 20, 30, 40, 60, 100, 200),
    cutoff=(5.0, 10.0, 20.0, math.inf),
    zeta: float = GRASP_ZETA,
    with_margins: bool = True,
    boundary: bool = True,
) -> Region:
    """The region of ``loop`` ("internal" or "contact") on a (K_f, K_i, f_c) grid."""
    kf, ki, cutoff = (np.asarray(x, dtype=float) for x in (kf, ki, cutoff))
    st = np.zeros((len(kf), len(ki), len(cutoff)), dtype=bool)
    me = np.zeros_like(st)
    w, _ = grasp_modes()
    for a, f in enumerate(kf):
        for c, fc in enumerate(cutoff):
            filt = low_pass(fc, FILTER_ORDER)
            for b, i in enumerate(ki):
                if loop == "internal":
                    lps = [internal_loop(f, i, filt, float(x), zeta, latency) for x in w]
                else:
                    lps = [contact_loop(f, i, CHOSEN["kv"][0], filt, latency, zeta=zeta)]
                st[a, b, c] = all(lp.stable() for lp in lps)
                if with_margins and st[a, b, c]:
                    me[a, b, c] = worst([margins(lp) for lp in lps]).meets()
    bnd = None
    if boundary:
        bnd = np.array([[ki_limit(loop, f, fc, latency, zeta) for fc in cutoff] for f in kf])
    return Region(loop, latency, kf, ki, cutoff, st, me, bnd)


def plot_region(
    path,
    latencies=(1, 2, 3),
    kf=tuple(0.1 * k for k in range(11)),
    cutoffs=(5.0, 10.0, 20.0, math.inf),
):
    """Figure: the boundary K_i,max(K_f) of the internal and contact loops per filter cutoff
    and latency, with ``CHOSEN`` marked (matplotlib's object API, no pyplot state)."""
    from matplotlib.figure import Figure  # on use: every multiarm command imports this module

    fig = Figure(figsize=(11, 4.2))
    axes = fig.subplots(1, 2, sharey=False)
    styles = {1: ":", 2: "-", 3: "--"}
    for ax, loop in zip(axes, ("internal", "contact"), strict=True):
        for k, fc in enumerate(cutoffs):
            for d in latencies:
                b = [ki_limit(loop, float(f), fc, d) for f in kf]
                ax.plot(
                    kf,
                    b,
                    styles.get(d, "-"),
                    color=f"C{k}",
                    label=f"f_c {'∞' if not math.isfinite(fc) else f'{fc:g} Hz'}, d={d}",
                )
        if loop == "internal":
            for kfc, kic, lab in zip(
                CHOSEN["kf_internal"], CHOSEN["ki_internal"], ("force", "moment"), strict=True
            ):
                ax.plot([kfc], [kic], "k*", ms=10)
                ax.annotate(lab, (kfc, kic), textcoords="offset points", xytext=(6, 4))
        else:
            ax.plot([CHOSEN["kf"][0]], [CHOSEN["ki"][0]], "k*", ms=10)
        ax.set_yscale("log")
        ax.set_xlabel("K_f")
        ax.set_ylabel("largest stable K_i (1/s)")
        ax.set_title(f"{loop} loop: stable below the curves (ζ {GRASP_ZETA:g}, T 7 ms)")
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


__all__ = [
    "damped_mass",
    "CHOSEN",
    "FILTER_CUTOFF_HZ",
    "Filter",
    "Loop",
    "Margins",
    "Region",
    "SS",
    "chosen_loops",
    "chosen_margins",
    "contact_loop",
    "grasp_modes",
    "internal_loop",
    "internal_loops",
    "internal_mimo",
    "internal_noise_rms",
    "stationary_covariance",
    "ki_limit",
    "low_pass",
    "margins",
    "margins_table",
    "plot_region",
    "position_loop",
    "rigid_characteristic",
    "rigid_loop",
    "stability_region",
    "velocity_low_pass",
    "zoh",
]


def write_results(folder="results/gains") -> dict:
    """results/gains/: margins.md (``margins_table`` at ζ 0.1 and 0.05), margins.json,
    region.png (``plot_region``), and the chosen gains with the noise RMS."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    rows: list = []
    table = margins_table(zetas=(GRASP_ZETA, 0.05), rows=rows)
    c = CHOSEN
    f, m = internal_noise_rms(c["kf_internal"], c["ki_internal"], low_pass(FILTER_CUTOFF_HZ))
    w, _ = grasp_modes()
    data = {
        "chosen": {k: list(v) for k, v in c.items()},
        "filter_cutoff_hz": FILTER_CUTOFF_HZ,
        "filter_order": FILTER_ORDER,
        "margins": rows,
        "internal_noise_rms": {"force_N": f, "moment_Nm": m},
        "grasp_modes_rad_s": [float(x) for x in w],
        "ki_limit": {
            loop: {
                str(d): {
                    str(fc): ki_limit(
                        loop, c["kf"][0] if loop == "contact" else c["kf_internal"][0], fc, d
                    )
                    for fc in (5.0, 10.0, 20.0, math.inf)
                }
                for d in (1, 2, 3)
            }
            for loop in ("internal", "contact")
        },
    }
    floors = (
        f"meets: GM ≥ {GM_MIN_DB:g} dB and PM ≥ {PM_MIN_DEG:g}° (position: PM ≥ "
        f"{POSITION_PM_MIN_DEG:g}°); the shipped latency is d = 2 (one sample of delay)."
    )
    (out / "margins.md").write_text(table + "\n\n" + floors + "\n")
    (out / "margins.json").write_text(json.dumps(data, indent=1, default=float) + "\n")
    plot_region(out / "region.png")
    return data


if __name__ == "__main__":  # python -m generator.simulation.control.force_loop
    print(margins_table())
    write_results()
