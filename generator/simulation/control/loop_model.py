"""The loop model: every piece of the sampled cell in one linear loop per direction.

One concept: a direction of the cell (a grasp mode of one hand, the push along the contact
normal, a principal direction of the object's pose) as the runtime and the realistic plant run
it, linearised about the operating point, as ONE discrete-time linear system whose update is
written in the order the runtime computes it (``SampledLoop.step``): the ZOH plant with its
joint friction, the samples of delay, the encoders' backward difference and low-pass, the
wrist filter, the force PI (backward Euler), K_v and the pose PD, and the joint disturbance
observer with its torque history. The matrices are read off that update by probing it with
unit vectors (it is linear), so the model cannot drift from the order of operations it
states. ``force_loop`` keeps the earlier, smaller loops (no observer, no friction) and the
shared numerics (``SS``, ``zoh``, ``low_pass``, ``margins``).

What each step does (sample k, the plant's state at t_k; d = delay + 1, δ = delay)
    f   = the wrist's spring force, x, v = the hands' position and velocity (the plant's)
    v̂   = v̂⁻ + α ((x − x⁻)/T − v̂⁻), α = T/(T + τ)        (encoders; exact: v̂ = v)
    y   = wrist filter(f);  e = −y;  I = I⁻ + T e;  c = K_f e + K_i I − K_v v̂ − M (K_p x + K_d v̂)
    raw = m (v̂ − v̂⁻)/T + f⁻ − ½ (u_{k−1−δ} + u_{k−2−δ})  (the observer, runtime_observer.c:
          D a + Jᵀ f − the mean of the two torques applied around t_{k−1})
    d̂   = d̂⁻ + β (raw − d̂⁻), β = 1 − exp(−2π f_dob T);   u_k = c − d̂
    the plant gets u_{k−δ} over [t_k, t_{k+1})
References are zero (the loop's stability and margins do not depend on them); saturation,
anti-windup, the observer's clamp and the runtime's warm-up are left out (inactive about a
stable operating point).

Joint friction, linearised about the operating speed
    The plant's friction is b θ̇ + c tanh(θ̇ / w) per joint (the realistic profile: twice the
    description's). The controller compensates its identified friction at the REFERENCE
    velocity (a feed-forward: no feedback), so what the loop sees is the plant's friction
    acting on the deviation from the reference: its slope. The viscous part is b at any
    speed. The Coulomb part's slope c/w · sech²(θ̇/w) vanishes at the operating speeds of the
    experiments (|θ̇| ≫ w = 1e-3 rad/s) and is left out: a stated, conservative equivalent (it
    only adds damping where it acts). What the observer does with Coulomb friction near
    zero velocity is a disturbance, not a change of the loop: at a reversal the friction
    steps by 2c and the observer's estimate follows it as 1 − exp(−2π f_dob t); the loop's
    response to that step at the plant input is ``reversal_peak``. In task space the joint
    damping B acts on a hand as Λ J D⁻¹ B D⁻¹ Jᵀ Λ (J⁻ᵀ B J⁻¹ for a square J); a grasp mode
    φ_j (mass-normalised) gets b_j = φ_jᵀ B_h φ_j (modal damping; the cross terms are left
    out, as the grasp spring's damping is modal).

Directions (the mode and two-mass plants of ``force_loop``, with friction and the observer)
    internal  every grasp mode of every hand (object fixed, unit modal mass, k = ω², the
              grasp's modal damping 2ζω plus b_j), both PI pairs (force, moment) on each.
    contact   the push along the contact normal: the hands' lumped mass M_h on r grasp
              springs, the object, the environment's k_e, c_e; the force PI on the grasp force,
              K_v on the hands' velocity; observer mass M_h.
    position  the object's six principal directions: hands, grasp springs, object; the pose PD
              on the hands' position and velocity, scaled by the model's mass M_h + m_o.

Margins: the loop is broken at the plant input (``force_loop.margins``: GM at the phase
crossings, PM at the unit-gain crossings); stability from the closed loop's spectral radius.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...description.system import ObjectDescription
from ..plant.profile import GraspCompliance
from . import force_loop as fl


@dataclass(frozen=True)
class Feedback:
    """The law's feedback along one direction, as the runtime computes it."""

    T: float
    """s: the control period."""
    latency: int
    """d ≥ 1: samples from a measurement to the first measurement its torque affects."""
    kf: float = 0.0
    """K_f on the filtered force error (–)."""
    ki: float = 0.0
    """K_i (s⁻¹), backward-Euler integral."""
    kv: float = 0.0
    """K_v (N s/m) on the estimated hands' velocity."""
    kp: float = 0.0
    """M K_p (N/m): the pose gain times the model's mass."""
    kd: float = 0.0
    """M K_d (N s/m)."""
    wrist_hz: float | None = None
    """The wrist filter's cutoff (Hz; None: unfiltered), one first-order section."""
    velocity_tau: float | None = 0.0
    """s: the encoders' velocity low-pass after the backward difference; None: exact θ̇."""
    dob_hz: float = 0.0
    """The disturbance observer's cutoff (Hz); 0: off."""
    dob_mass: float = 1.0
    """The model's mass in the observer's D a term along this direction."""


@dataclass(frozen=True)
class Direction:
    """A continuous linear plant along one direction: ẋ = A x + B p (p the force on the
    hands); rows of C: the wrist's spring force, the hands' position, the hands' velocity."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    label: str = ""


def mode_direction(omega: float, zeta: float, b: float = 0.0, label: str = "") -> Direction:
    """A grasp mode (unit modal mass): ẍ = p − ω² x − (2ζω + b) ẋ; the spring force ω² x + 2ζω ẋ
    (the friction b acts on the hand, not through the sensor)."""
    return Direction(
        *_mode_matrices(omega, 2.0 * zeta * omega, b), label or f"mode {omega:.0f} rad/s"
    )


def chain_direction(
    m_hands: float,
    m_object: float,
    k: float,
    c: float,
    b_hands: float = 0.0,
    k_env: float = 0.0,
    c_env: float = 0.0,
    label: str = "",
) -> Direction:
    """``force_loop.two_mass_dynamics`` (hands with their friction, grasp springs, object,
    environment) with this module's output rows. State [x_h, v_h, x_o, v_o]."""
    A, B = fl.two_mass_dynamics(m_hands, m_object, k, c, k_env, c_env, b_hands)
    C = np.array([[k, c, -k, -c], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    return Direction(A, B, C, label)


def probed(update, n: int) -> np.ndarray:
    """The matrix of a linear map of R^n (``update``), column by column on unit vectors."""
    A = np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        A[:, i] = update(e)
    return A


@dataclass
class SampledLoop:
    """One direction under the law (module docstring): ``step`` is the runtime's order of
    operations; ``open_loop`` the system broken at the plant input; ``radius``, ``stable``,
    ``loop_response`` as ``force_loop.Loop`` has them (so ``force_loop.margins`` applies)."""

    direction: Direction
    feedback: Feedback
    label: str = ""
    _layout: dict = field(init=False, repr=False)

    def __post_init__(self):
        fb = self.feedback
        if fb.latency < 1:
            raise ValueError(f"latency: d >= 1 sample, not {fb.latency}")
        self.T = fb.T
        G = fl.zoh(self.direction.A, self.direction.B, self.direction.C, fb.T)
        self._Ad, self._Bd, self._C = G.A, G.B[:, 0], self.direction.C
        self._filter = fl.low_pass(fb.wrist_hz, 1, fb.T).ss()
        delay = fb.latency - 1
        sizes = {
            "plant": G.A.shape[0],
            "u": delay + 2,  # u_{k−1} … u_{k−2−δ}: the applied torque and the observer's history
            "filter": self._filter.n,
            "integral": 1,
            "x_prev": 1,
            "v_prev": 1,
            "f_prev": 1,
            "dob": 1,
        }
        self._layout, i = {}, 0
        for name, n in sizes.items():
            self._layout[name] = slice(i, i + n)
            i += n
        self.n = i

    def step(self, s: np.ndarray, w: float | None = None) -> tuple[np.ndarray, float]:
        """(next state, the command applied over this period) from state ``s``; with ``w``
        the plant takes w instead (the loop broken at its input)."""
        fb, L = self.feedback, self._layout
        xp, uh = s[L["plant"]], s[L["u"]]
        f, x, v = self._C @ xp
        x_prev, v_prev = s[L["x_prev"]][0], s[L["v_prev"]][0]
        if fb.velocity_tau is None:
            vh = v
        else:
            alpha = fb.T / (fb.T + fb.velocity_tau)
            vh = v_prev + alpha * ((x - x_prev) / fb.T - v_prev)
        F = self._filter
        xf = s[L["filter"]]
        y = float((F.C @ xf)[0] + F.D[0, 0] * f) if F.n else float(F.D[0, 0] * f)
        xf_next = F.A @ xf + F.B[:, 0] * f if F.n else xf
        e = -y
        integral = s[L["integral"]][0] + fb.T * e
        c = fb.kf * e + fb.ki * integral - fb.kv * vh - fb.kp * x - fb.kd * vh
        dob = s[L["dob"]][0]
        delay = fb.latency - 1
        if fb.dob_hz > 0.0:
            raw = (
                fb.dob_mass * (vh - v_prev) / fb.T
                + s[L["f_prev"]][0]
                - 0.5 * (uh[delay] + uh[delay + 1])
            )
            beta = -math.expm1(-2.0 * math.pi * fb.dob_hz * fb.T)
            dob = dob + beta * (raw - dob)
        u = c - dob
        applied = uh[delay - 1] if delay >= 1 else u
        p = applied if w is None else w
        out = np.zeros_like(s)
        out[L["plant"]] = self._Ad @ xp + self._Bd * p
        out[L["u"]] = np.r_[u, uh[:-1]]
        out[L["filter"]] = xf_next
        out[L["integral"]] = integral if fb.ki != 0.0 else 0.0
        out[L["x_prev"]] = x
        out[L["v_prev"]] = vh
        out[L["f_prev"]] = f
        out[L["dob"]] = dob if fb.dob_hz > 0.0 else 0.0  # off: no state (no pole at 1)
        return out, float(applied)

    def open_loop(self) -> fl.SS:
        """w (the plant's input) → the command the law applies (the loop broken there)."""
        n = self.n
        A, C = np.zeros((n, n)), np.zeros((1, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = 1.0
            A[:, i], C[0, i] = self.step(e, 0.0)
        b, d = self.step(np.zeros(n), 1.0)
        return fl.SS(A, b.reshape(n, 1), C, [[d]])

    def closed_A(self) -> np.ndarray:
        return probed(lambda s: self.step(s)[0], self.n)

    def loop_response(self, theta: np.ndarray) -> np.ndarray:
        """L(e^{jθ}) at the plant input (negative feedback: the closed loop is 1 + L)."""
        return -self.open_loop().freq(theta)[:, 0, 0]

    def radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_A()))))

    def stable(self) -> bool:
        return self.radius() < 1.0 - 1e-9

    def reversal_peak(self, torque_step: float = 1.0, seconds: float = 2.0) -> float:
        """The largest |spring force| after a step disturbance ``torque_step`` at the plant
        input (a Coulomb reversal the compensation missed), from rest: what the observer and
        the force loop let through."""
        s, peak = np.zeros(self.n), 0.0
        L = self._layout
        for _ in range(int(round(seconds / self.T))):
            applied = self.step(s)[1]
            s, _ = self.step(s, applied + torque_step)
            peak = max(peak, abs(float(self._C[0] @ s[L["plant"]])))
        return peak


# --------------------------------------------------------------------------------------------
# The cell's directions, from the description and the plant profile


@dataclass(frozen=True)
class CellDirections:
    """Per arm at home, at the grasp point O_a (where each hand's grasp spring acts): the tip
    inertia Λ_b (``force_loop.CellInertia.tip``) and X = Λ_b J_b D⁻¹, through which a joint
    damping B acts there as X B Xᵀ; the description's viscous and Coulomb friction (link
    side)."""

    cell: fl.CellInertia
    X: tuple
    viscous: tuple
    coulomb: tuple
    """Per arm (2, n): Tc+ (moving forwards) and |Tc−| (backwards)."""

    def tip_damping(self, joint_damping: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Per arm X B Xᵀ for the joint damping vectors (one per arm)."""
        return [X @ np.diag(b) @ X.T for X, b in zip(self.X, joint_damping, strict=True)]


def cell_directions(system) -> CellDirections:
    """``CellDirections`` of a system description (home state, rotor inertia in D), from
    ``force_loop.cell_inertia``'s tip Jacobians and mass matrices."""
    cell = fl.cell_inertia(system)
    Xs = tuple(
        lam @ Jb @ np.linalg.inv(D)
        for lam, Jb, D in zip(cell.tip, cell.tip_jacobian, cell.mass_matrix, strict=True)
    )
    visc = tuple(np.array([float(j.viscous) for j in m.arm.joints]) for m in system.arms)
    coul = tuple(
        np.array([[abs(j.coulomb[0]), abs(j.coulomb[1])] for j in m.arm.joints]).T
        for m in system.arms
    )
    return CellDirections(cell, Xs, visc, coul)


@dataclass(frozen=True)
class Operating:
    """What the loops are linearised at: the plant profile's departures and the hardware."""

    T: float = fl.T_S
    latency: int = 2
    grasp: GraspCompliance = field(default_factory=GraspCompliance)
    """The grasp spring–damper (its damping by the profile's rule on the PLANT's object)."""
    object_factor: float = fl.OBJECT_MASS_FACTOR
    friction_factor: float = 2.0
    """The plant's viscous friction relative to the description's."""
    velocity_tau: float | None = fl.VELOCITY_TAU
    k_env: float = fl.SCALE_K
    c_env: float = fl.SCALE_C
    joint_speeds: tuple | None = None
    """Per arm θ̇ (rad/s) the Coulomb friction is linearised at (None: fast, slope 0)."""
    coulomb_width: float = 0.05
    """rad/s: the plant's tanh width w of its Coulomb law (the Pinocchio plant's)."""

    def joint_damping(self, cd: CellDirections) -> list[np.ndarray]:
        """Per arm the plant's friction slope: its viscous b plus the Coulomb slope
        c/w · sech²(θ̇/w) at ``joint_speeds`` (both × ``friction_factor``; c = Tc+ for θ̇ > 0,
        |Tc−| otherwise, as the Pinocchio plant's law)."""
        out = []
        for i, (b, c) in enumerate(zip(cd.viscous, cd.coulomb, strict=True)):
            slope = np.zeros_like(b)
            if self.joint_speeds is not None:
                v = np.asarray(self.joint_speeds[i], dtype=float)
                x = np.minimum(np.abs(v) / self.coulomb_width, 350.0)
                slope = np.where(v > 0.0, c[0], c[1]) / self.coulomb_width / np.cosh(x) ** 2
            out.append(self.friction_factor * (b + slope))
        return out

    @classmethod
    def of_profile(
        cls,
        profile,
        period: float = fl.T_S,
        extra_delay: int = 0,
        grasp_scale: float = 1.0,
        grasp_stiffness: tuple[float, float] | None = None,
    ):
        """The operating point of a ``profile.PlantProfile`` with a compliant grasp at
        ``period``, ``extra_delay`` more samples of delay, the grasp stiffness × ``grasp_scale``
        (its damping from ζ, as ``robustness.make_profile`` scales it); ``grasp_stiffness``
        (k_t, k_r) replaces the scaled stiffness (a plant whose grasp is not the profile's
        spring: ``plant.mujoco_weld``), the damping then from ζ."""
        g = profile.grasp
        if g is None:
            raise ValueError("the loop model needs a compliant grasp (a rigid one is algebraic)")
        if grasp_stiffness is not None:
            g = dataclasses.replace(
                g, k_t=grasp_stiffness[0], k_r=grasp_stiffness[1], c_t=None, c_r=None
            )
        else:
            root = math.sqrt(grasp_scale)
            g = dataclasses.replace(
                g,
                k_t=g.k_t * grasp_scale,
                k_r=g.k_r * grasp_scale,
                c_t=None if g.c_t is None else g.c_t * root,
                c_r=None if g.c_r is None else g.c_r * root,
            )
        enc = profile.encoders
        tau = None if enc is None or enc.velocity == "plant" else float(enc.filter_time)
        mm = profile.mismatch
        return cls(
            T=float(period),
            latency=int(profile.delay) + 1 + int(extra_delay),
            grasp=g,
            object_factor=1.0 + (mm.object_mass if mm is not None else 0.0),
            friction_factor=float(mm.friction) if mm is not None else 1.0,
            velocity_tau=tau,
        )

    def grasp_damping(self, cell: fl.CellInertia) -> tuple[float, float]:
        """(c_t, c_r) of one hand's grasp spring: ``GraspCompliance.damping`` on the plant's
        object (the description's × ``object_factor``)."""
        plant_object = ObjectDescription(
            mass=cell.object_mass * self.object_factor,
            inertia=np.asarray(cell.object_inertia) * self.object_factor,
        )
        return self.grasp.damping(plant_object)


def _feedback(op: Operating, gains, **kw) -> Feedback:
    return Feedback(
        T=op.T,
        latency=op.latency,
        wrist_hz=gains.filter_hz if gains.filter_hz > 0 else None,
        velocity_tau=op.velocity_tau,
        dob_hz=float(gains.dob_hz),
        **kw,
    )


def internal_loops(cd: CellDirections, gains, op: Operating) -> list[SampledLoop]:
    """Every grasp mode of every hand (object fixed), K φ = ω² Λ_b φ at O_a; the mode's
    damping and friction φᵀ C φ, φᵀ B φ; its PI the force and moment gains weighted by the
    mode's translational share of strain energy (a pure force or moment mode gets that pair)."""
    c_t, c_r = op.grasp_damping(cd.cell)
    C = np.diag([c_t] * 3 + [c_r] * 3)
    loops = []
    tip_b = cd.tip_damping(op.joint_damping(cd))
    for i, (lam, B) in enumerate(zip(cd.cell.tip, tip_b, strict=True)):
        w, Phi = fl.grasp_modes(op.grasp.k_t, op.grasp.k_r, lam)
        for j in range(6):
            phi = Phi[:, j]
            share = float(op.grasp.k_t * phi[:3] @ phi[:3]) / float(w[j] ** 2)
            direction = Direction(
                *_mode_matrices(w[j], float(phi @ C @ phi), float(phi @ B @ phi)),
                label=f"internal arm {i} mode {w[j]:.0f} rad/s",
            )
            fb = _feedback(
                op,
                gains,
                kf=_mix(gains.kf_internal, share),
                ki=_mix(gains.ki_internal, share),
            )
            loops.append(SampledLoop(direction, fb, direction.label))
    return loops


def _mix(pair, share: float) -> float:
    """The force gain weighted by ``share``, the moment gain by the rest."""
    return share * pair[0] + (1.0 - share) * pair[1]


def _mode_matrices(omega: float, c: float, b: float):
    A = np.array([[0.0, 1.0], [-(omega**2), -(c + b)]])
    C = np.array([[omega**2, c], [1.0, 0.0], [0.0, 1.0]])
    return A, np.array([[0.0], [1.0]]), C


def _chain(cd: CellDirections, op: Operating, i: int, env: bool) -> Direction:
    """Direction i (x, y, z, rx, ry, rz at O_a): the hands' tip inertias and friction summed,
    r grasp springs in parallel (at O_a: k_t along a translation, k_r about a rotation)."""
    cell, r = cd.cell, len(cd.cell.tip)
    Mh = float(sum(L[i, i] for L in cell.tip))
    bh = float(sum(B[i, i] for B in cd.tip_damping(op.joint_damping(cd))))
    c_t, c_r = op.grasp_damping(cell)
    if i < 3:
        mo, k, c = cell.object_mass * op.object_factor, r * op.grasp.k_t, r * c_t
    else:
        mo = float(cell.object_inertia[i - 3, i - 3]) * op.object_factor
        k, c = r * op.grasp.k_r, r * c_r
    ke, ce = (op.k_env, op.c_env) if env else (0.0, 0.0)
    name = "x y z rx ry rz".split()[i]
    return chain_direction(Mh, mo, k, c, bh, ke, ce, label=name)


def contact_loop(cd: CellDirections, gains, op: Operating) -> SampledLoop:
    """The push along world z at O_a on the environment."""
    d = _chain(cd, op, 2, env=True)
    Mh = float(sum(L[2, 2] for L in cd.cell.tip))
    fb = _feedback(op, gains, kf=gains.kf[0], ki=gains.ki[0], kv=gains.kv[0], dob_mass=Mh)
    return SampledLoop(d, fb, "contact z")


def position_loops(cd: CellDirections, gains, op: Operating) -> list[SampledLoop]:
    """The object pose PD in its six principal directions, M = the model's M_h + m_o."""
    out = []
    for i in range(6):
        d = _chain(cd, op, i, env=False)
        Mh = float(sum(L[i, i] for L in cd.cell.tip))
        mo = cd.cell.object_mass if i < 3 else float(cd.cell.object_inertia[i - 3, i - 3])
        k = i // 3
        M = Mh + mo
        fb = _feedback(op, gains, kp=M * gains.kp[k], kd=M * gains.kd[k], dob_mass=Mh)
        out.append(SampledLoop(d, fb, f"position {d.label}"))
    return out


def cell_loops(cd: CellDirections, gains, op: Operating, contact: bool | None = None) -> dict:
    """{"internal", "contact" (when the gains push: K_f, K_i or K_v set), "position"}."""
    out = {"internal": internal_loops(cd, gains, op), "position": position_loops(cd, gains, op)}
    if contact if contact is not None else (any(gains.kf) or any(gains.ki) or any(gains.kv)):
        out["contact"] = [contact_loop(cd, gains, op)]
    return out


__all__ = [
    "CellDirections",
    "Direction",
    "Feedback",
    "Operating",
    "SampledLoop",
    "cell_directions",
    "cell_loops",
    "chain_direction",
    "contact_loop",
    "internal_loops",
    "mode_direction",
    "position_loops",
    "probed",
]
