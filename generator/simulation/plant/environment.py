"""The environments of the paper's experiments (§5): a scale and a sinusoidal surface.

Both are penalty contacts at the object's contact point O_e (``system.contact.point`` in Σa;
on the dual-PUMA rod the middle of its underside). Each has ``contact_point`` and
``wrench(T_a, s_a)``: the wrench [force; moment about O_e] the ENVIRONMENT applies to the
object, in world axes, at object pose T_a (4, 4) and object twist s_a = [v_a; ω_a] (world, v_a
the velocity of O_a). The contact point's position and velocity are

    p_e = p_a + R_a c,    v_e = v_a + ω_a × (p_e − p_a),        c = contact_point.

The wrench the object applies to the environment, docs/model.md's f_e, is the negative:
f_e = −wrench(T_a, s_a). Both contacts are points, so the moment about O_e is zero.
``contact(T_a, s_a)`` returns the same evaluation in detail (``ContactState``: O_e's position
and velocity, penetration and its rate, normal, normal force, force).

Scale (``Scale``)
    A platform at height ``height`` (world z of its top surface, z up) on a spring-damper
    acting along world z only. With penetration δ = height − z_e and its rate δ̇ = −ż_e, the
    force on the object is F = (0, 0, max(0, k δ + c δ̇)) when δ > 0 and zero otherwise
    (unilateral: it pushes, never pulls). Defaults k = 2e4 N/m (20 N compresses it by 1 mm),
    c = 200 N s/m (damping ratio ≈ 0.58 against the rod's 1.5 kg alone; far more damped with
    the arms' reflected inertia behind it).

Sinusoidal surface (``SinusoidalSurface``)
    Height h(x) = z0 + A sin(2π (x − x0)/λ) + ρ(x − x0) over world x, independent of y, with
    ρ an optional roughness (``Roughness``). At the contact point's x, with slope h′:
      - normal n = (−h′, 0, 1)/√(1 + h′²) (pointing out of the surface, upwards);
      - penetration along the normal, to first order in the gap: δ = (h(x_e) − z_e)/√(1 + h′²);
        its rate δ̇ = −n · v_e (n taken as locally constant);
      - normal force F_n = max(0, k δ + c δ̇) when δ > 0, else 0; k = 2e4 N/m, c = 200 N s/m
        by default (as the scale);
      - optional Coulomb friction against the tangential velocity v_t = v_e − (n · v_e) n:
        F_t = −μ F_n tanh(|v_t|/w) v_t/|v_t|, smoothed over w = ``friction_width`` = 5 mm/s
        (the friction's slope μ F_n/w = 200 N s/m at μ = 0.1 and 10 N, which the integrator's
        1 ms step resolves even against the rod's 1.5 kg alone: 0.13 per step).
    The force on the object is F_n n + F_t, at O_e.
    The contact is modelled at O_e only: the surface is a track under the rod's contact point
    (a surface varying along the rod would touch its other points, which are not modelled).

Roughness (``Roughness``)
    ρ(x) = Σ_k a_k sin(2π x/λ_k + φ_k): a few sinusoids of short wavelengths λ_k (default 12,
    7.7 and 5 mm), amplitudes a_k drawn from the seed and scaled so Σ|a_k| = ``amplitude``
    (default 0.2 mm, the bound of |ρ|), phases φ_k uniform from the seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

SCALE_STIFFNESS = 2.0e4
"""N/m: 20 N at 1 mm compression."""
SCALE_DAMPING = 200.0
"""N s/m."""
SURFACE_STIFFNESS = 2.0e4
"""N/m, along the surface normal."""
SURFACE_DAMPING = 200.0
"""N s/m, along the surface normal."""
FRICTION_WIDTH = 5e-3
"""m/s: the tanh smoothing of the surface's Coulomb friction."""
ROUGHNESS_AMPLITUDE = 2e-4
"""m: bound Σ|a_k| of the roughness."""
ROUGHNESS_WAVELENGTHS = (0.012, 0.0077, 0.005)
"""m."""


@dataclass(frozen=True)
class ContactState:
    """The contact at one object state (world axes)."""

    p_e: np.ndarray
    """(3,) position of O_e."""
    v_e: np.ndarray
    """(3,) velocity of O_e."""
    penetration: float
    """δ (m), > 0 in contact (the scale's compression; the surface's normal penetration)."""
    rate: float
    """δ̇ (m/s)."""
    normal: np.ndarray
    """(3,) unit direction of the normal force on the object."""
    normal_force: float
    """F_n ≥ 0 (N), the normal force's magnitude."""
    force: np.ndarray
    """(3,) total force on the object at O_e (normal + friction)."""


def contact_kinematics(
    T_a: np.ndarray, s_a: np.ndarray, contact_point: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(p_e, v_e): position and velocity of the contact point O_e (world)."""
    R, p_a = T_a[:3, :3], T_a[:3, 3]
    lever = R @ np.asarray(contact_point, dtype=float)
    w = s_a[3:]
    w_x_l = np.array(
        [
            w[1] * lever[2] - w[2] * lever[1],
            w[2] * lever[0] - w[0] * lever[2],
            w[0] * lever[1] - w[1] * lever[0],
        ]
    )
    return p_a + lever, s_a[:3] + w_x_l


@dataclass(frozen=True)
class Scale:
    """A scale: a unilateral spring-damper along world z under O_e (see the module docstring)."""

    height: float
    """World z of the scale's top at rest (m)."""
    contact_point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """O_e in Σa (m)."""
    stiffness: float = SCALE_STIFFNESS
    damping: float = SCALE_DAMPING

    def penetration(self, p_e: np.ndarray, v_e: np.ndarray) -> tuple[float, float]:
        """(δ, δ̇): compression of the scale and its rate (m, m/s); δ < 0 when not touching."""
        return self.height - float(p_e[2]), -float(v_e[2])

    def normal_force(self, p_e: np.ndarray, v_e: np.ndarray) -> float:
        """The force (N, ≥ 0) the scale pushes up with: max(0, k δ + c δ̇) if δ > 0 else 0."""
        d, dd = self.penetration(p_e, v_e)
        if d <= 0.0:
            return 0.0
        return max(0.0, self.stiffness * d + self.damping * dd)

    def contact(self, T_a: np.ndarray, s_a: np.ndarray) -> ContactState:
        p_e, v_e = contact_kinematics(T_a, s_a, self.contact_point)
        d, dd = self.penetration(p_e, v_e)
        fn = self.normal_force(p_e, v_e)
        up = np.array([0.0, 0.0, 1.0])
        return ContactState(
            p_e=p_e, v_e=v_e, penetration=d, rate=dd, normal=up, normal_force=fn, force=fn * up
        )

    def wrench(self, T_a: np.ndarray, s_a: np.ndarray) -> np.ndarray:
        """(6,) the scale's wrench on the object, [0, 0, F; 0, 0, 0] at O_e."""
        p_e, v_e = contact_kinematics(T_a, s_a, self.contact_point)
        return np.array([0.0, 0.0, self.normal_force(p_e, v_e), 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class Roughness:
    """A sum of a few short-wavelength sinusoids (see the module docstring)."""

    amplitude: float = ROUGHNESS_AMPLITUDE
    wavelengths: Sequence[float] = ROUGHNESS_WAVELENGTHS
    seed: int = 0

    def components(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a_k, λ_k, φ_k): amplitudes (Σ|a_k| = amplitude), wavelengths, phases."""
        rng = np.random.default_rng(self.seed)
        lam = np.asarray(self.wavelengths, dtype=float)
        w = rng.uniform(0.5, 1.0, lam.size)
        a = self.amplitude * w / w.sum()
        phi = rng.uniform(0.0, 2.0 * np.pi, lam.size)
        return a, lam, phi


@dataclass(frozen=True)
class SinusoidalSurface:
    """z = z0 + A sin(2π (x − x0)/λ) + roughness, penalty contact along the normal."""

    z0: float
    """Mean height (m, world z)."""
    amplitude: float = 0.005
    """A (m)."""
    wavelength: float = 0.2
    """λ (m)."""
    x0: float = 0.0
    """World x at which the sinusoid's phase is zero (m)."""
    contact_point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """O_e in Σa (m)."""
    stiffness: float = SURFACE_STIFFNESS
    damping: float = SURFACE_DAMPING
    friction: float = 0.0
    """Coulomb coefficient μ (0: frictionless)."""
    friction_width: float = FRICTION_WIDTH
    roughness: Roughness | None = None

    def __post_init__(self):
        comps = (
            self.roughness.components()
            if self.roughness is not None
            else (np.zeros(0), np.ones(0), np.zeros(0))
        )
        object.__setattr__(self, "_rough", comps)

    def profile(self, x: float, rough: bool = True) -> tuple[float, float, float]:
        """(h, h′, h″) at world x; ``rough=False`` leaves the roughness out (the nominal
        surface the experiment's references follow)."""
        k = 2.0 * math.pi / self.wavelength
        s = x - self.x0
        sn, cs = math.sin(k * s), math.cos(k * s)
        h = self.z0 + self.amplitude * sn
        dh = self.amplitude * k * cs
        ddh = -self.amplitude * k * k * sn
        if rough and self.roughness is not None:
            a, lam, phi = self._rough
            kk = 2.0 * np.pi / lam
            arg = kk * s + phi
            h += float(np.sum(a * np.sin(arg)))
            dh += float(np.sum(a * kk * np.cos(arg)))
            ddh -= float(np.sum(a * kk * kk * np.sin(arg)))
        return float(h), float(dh), float(ddh)

    def height(self, x: float, rough: bool = True) -> float:
        return self.profile(x, rough)[0]

    def normal(self, x: float) -> np.ndarray:
        """Unit outward normal (3,) at world x."""
        dh = self.profile(x)[1]
        return np.array([-dh, 0.0, 1.0]) / np.sqrt(1.0 + dh * dh)

    def penetration(self, p_e: np.ndarray, v_e: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(δ, δ̇, n): normal penetration (m, < 0 when apart), its rate and the normal."""
        h, dh, _ = self.profile(float(p_e[0]))
        norm = math.sqrt(1.0 + dh * dh)
        n = np.array([-dh / norm, 0.0, 1.0 / norm])
        return (h - float(p_e[2])) / norm, -float(n @ v_e), n

    def contact_force(self, p_e: np.ndarray, v_e: np.ndarray) -> tuple[np.ndarray, float]:
        """(F (3,), F_n): the force on the object at O_e and its normal magnitude (N)."""
        d, dd, n = self.penetration(p_e, v_e)
        if d <= 0.0:
            return np.zeros(3), 0.0
        fn = max(0.0, self.stiffness * d + self.damping * dd)
        F = fn * n
        if self.friction > 0.0 and fn > 0.0:
            vt = v_e - (n @ v_e) * n
            speed = math.sqrt(float(vt @ vt))
            if speed > 0.0:
                F = F - (self.friction * fn * math.tanh(speed / self.friction_width) / speed) * vt
        return F, fn

    def contact(self, T_a: np.ndarray, s_a: np.ndarray) -> ContactState:
        p_e, v_e = contact_kinematics(T_a, s_a, self.contact_point)
        d, dd, n = self.penetration(p_e, v_e)
        F, fn = self.contact_force(p_e, v_e)
        return ContactState(
            p_e=p_e, v_e=v_e, penetration=d, rate=dd, normal=n, normal_force=fn, force=F
        )

    def wrench(self, T_a: np.ndarray, s_a: np.ndarray) -> np.ndarray:
        """(6,) the surface's wrench on the object, [F_n n + F_t; 0] at O_e."""
        p_e, v_e = contact_kinematics(T_a, s_a, self.contact_point)
        F, _ = self.contact_force(p_e, v_e)
        return np.concatenate([F, np.zeros(3)])
