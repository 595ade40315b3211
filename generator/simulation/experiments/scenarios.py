"""The paper's three experiments (§5) as configs, bound to a system with their references.

Configs (frozen dataclasses; ``EXPERIMENTS`` maps the names to the classes)
    ``Track``   — rest, a straight line, rest, a full circle in a vertical plane (rod level
                 throughout), rest, a rotation about a fixed vertical axis through O_a and back,
                 rest. No environment; internal force reference zero.
    ``Press``   — the rod's contact point O_e starts touching a scale (zero force); the desired
                 push ramps to 20 N and holds. Internal force reference zero.
    ``Surface`` — O_e starts touching a sinusoidal surface; the push ramps to 9.8 N (1 kgf),
                 then the rod slides one wavelength along +x keeping it, then stops and holds.
                 Internal force reference zero. Optional friction and roughness.
    Every segment is a quintic (minimum-jerk) blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ between rests, so
    z_d, u_d and du_d are continuous (du_d has zero ends on every segment) and du_d is the exact
    derivative of u_d.

Bound to a system (``Scenario(system, experiment)``)
    - start pose T_a0 = the system's home object pose translated by ``start_offset`` (world);
      start state: ``closed_chain.state_from_object(system, T_a0, 0)`` — the object at rest,
      each arm's inverse kinematics from its home configuration.
    - environment placed for the experiment: the scale's top at O_e's height at T_a0; the
      surface's mean height z0 and phase origin x0 such that h(x_e0) = z_e0 (touching, zero
      force, the sinusoid at a zero crossing rising towards +x).
    - ``references(t)``: the C runtime's inputs (docs/model.md#hybrid-control-law-7,
      runtime_c/include/multiarm_runtime.h)
        z_d  = [p_a; φ_a; 0 …]   φ_a = log(R_a) the rotation vector (so R_a = exp φ_a), the
                                 internal pose 0 (rigid grasp) — 6r entries;
        u_d  = [v_a; ω_a; 0 …]   world axes;
        du_d = [a_a; α_a; 0 …]   the analytic time derivatives of u_d;
        h_d  = [f_e; 0 …]        f_e the wrench the OBJECT applies to the ENVIRONMENT at O_e.
      Sign of f_e: z is up; the object pushes the scale (or surface) DOWN, so pressing with F
      newtons is f_e = (0, 0, −F, 0, 0, 0); the environment pushes the object up with +F
      (``environment`` returns that wrench; f_e is its negative).
      In the force-controlled direction (world z, S_e = diag(1, 1, 0, 1, 1, 1)) the motion
      references are not tracked by the position loop but feed the law's K_v (u_d − u_c) term
      and the sensor map's ṡ_a; they are set to where the object should be: for ``press``
      z_d = z_0 − F(t)/k (the scale's compression at the desired force), for ``surface``
      z_d = z_0 + h(x_e(t)) − h(x_e0) − F(t)/k along the nominal (smooth) surface, with their
      exact derivatives (the 1/√(1+h′²) slope corrections of the penetration, ≤ 2.5 % of
      F/k ≈ 0.5 mm, are left out).
    - ``check_path``: inverse kinematics along the reference (continuation from the previous
      sample) giving the joint path, its joint-limit margins and the smallest singular value of
      every hand Jacobian.
    - ``reachable(system, config)``: every motion is relative to the system's home object pose,
      with the paper's amplitudes (0.1 m line, 5 cm circle, 20° turn; the surface's 0.2 m
      slide over a 5 mm sinusoid); a system that cannot follow them gets them scaled
      (``scaled``: the same shape and timing) by the first of ``MOVE_SCALES`` (1, 0.75, 0.5,
      0.35, 0.25) whose path passes ``check_path``. Every preset passes at 1.

The simulation loop is ``harness.run``; a cell to run them in is ``cell.Cell``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pinocchio as pin

from ...description.system import SystemDescription
from ...reference.closed_chain import (
    ClosedChainState,
    InverseKinematicsError,
    home_object_pose,
    state_from_object,
)
from ...reference.models import ArmReference
from ..plant.environment import (
    SCALE_DAMPING,
    SCALE_STIFFNESS,
    SURFACE_DAMPING,
    SURFACE_STIFFNESS,
    Roughness,
    Scale,
    SinusoidalSurface,
    contact_kinematics,
)

SHORT_TRACK = 0.4
"""``Track.compressed``'s default factor: the 10 s track in 4 s, every segment kept."""
MIN_SINGULAR = 0.05
"""Smallest singular value of every hand Jacobian (world-aligned, [v; ω], m and rad) accepted
along an experiment's path."""
SPEED_FRACTION = 0.8
"""The largest share of a joint's speed limit (the description's ``velocity``) the reference
may ask: the rest is the feedback's and the measured velocity's. The runtime faults when a
measured |θ̇| passes its ``qd_max`` (the limit), and at 1 ms with the paper's 1e-4 rad encoders
the velocity estimate moves in steps of q / T = 0.1 rad/s: the UR10 pair + Jaco's track, its
Jaco wrist asked 98 % of its 0.84 rad/s, faulted there on every seed at 1 ms."""


# --------------------------------------------------------------------------------------------
# Time scaling and motion


def quintic(t: float, t0: float, duration: float) -> tuple[float, float, float]:
    """(s, ṡ, s̈) of the minimum-jerk blend from 0 at t0 to 1 at t0 + duration (constant
    outside; zero velocity and acceleration at both ends)."""
    tau = (t - t0) / duration
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / duration
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / duration**2
    return s, ds, dds


@dataclass(frozen=True)
class Motion:
    """The object's desired motion at one time (world axes)."""

    p: np.ndarray
    """(3,) position of O_a."""
    R: np.ndarray
    """(3, 3) orientation."""
    v: np.ndarray
    """(3,) velocity of O_a."""
    w: np.ndarray
    """(3,) angular velocity."""
    a: np.ndarray
    """(3,) acceleration of O_a."""
    alpha: np.ndarray
    """(3,) angular acceleration."""

    @property
    def T(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R, self.p
        return T

    @property
    def twist(self) -> np.ndarray:
        return np.concatenate([self.v, self.w])


def _rest(p: np.ndarray, R: np.ndarray) -> Motion:
    z = np.zeros(3)
    return Motion(
        p=np.array(p, dtype=float),
        R=np.array(R, dtype=float),
        v=z,
        w=z.copy(),
        a=z.copy(),
        alpha=z.copy(),
    )


@dataclass(frozen=True)
class References:
    """The C runtime's reference inputs at one time (each 6r; see the module docstring)."""

    z_d: np.ndarray
    u_d: np.ndarray
    du_d: np.ndarray
    h_d: np.ndarray


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# --------------------------------------------------------------------------------------------
# The experiments


@dataclass(frozen=True)
class Track:
    """Straight line, circle (rod level), rotation about a fixed axis; no contact."""

    name: ClassVar[str] = "track"
    start_offset: Sequence[float] = (0.0, 0.0, 0.0)
    """Start position of O_a relative to the home object pose (m, world)."""
    line: Sequence[float] = (0.10, 0.05, 0.05)
    """Displacement of the straight line (m, world)."""
    line_time: float = 1.5
    circle_radius: float = 0.05
    """m. The circle starts and ends at the end of the line; its centre is at −radius·e1."""
    circle_axes: tuple[Sequence[float], Sequence[float]] = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    """(e1, e2) orthonormal, spanning the circle's plane (default the vertical x–z plane);
    the circle runs from e1 towards e2."""
    circle_time: float = 3.0
    rotation_axis: Sequence[float] = (0.0, 0.0, 1.0)
    """World direction of the fixed axis, through O_a (the rod stays level about z)."""
    rotation_angle: float = 20.0
    """Degrees, turned out and back."""
    rotation_time: float = 1.5
    """Each way."""
    rest: float = 0.5
    """Rest before, between and after the segments (s)."""

    @property
    def duration(self) -> float:
        return 5 * self.rest + self.line_time + self.circle_time + 2 * self.rotation_time

    def _times(self):
        t_line = self.rest
        t_circle = t_line + self.line_time + self.rest
        t_out = t_circle + self.circle_time + self.rest
        t_back = t_out + self.rotation_time + self.rest
        return t_line, t_circle, t_out, t_back

    def motion(self, t: float, T0: np.ndarray, environment=None) -> Motion:
        t_line, t_circle, t_out, t_back = self._times()
        p0, R0 = T0[:3, 3], T0[:3, :3]
        d = np.asarray(self.line, dtype=float)
        s, ds, dds = quintic(t, t_line, self.line_time)
        p, v, a = p0 + s * d, ds * d, dds * d
        e1, e2 = _unit(self.circle_axes[0]), _unit(self.circle_axes[1])
        rho = self.circle_radius
        s, ds, dds = quintic(t, t_circle, self.circle_time)
        psi, dpsi, ddpsi = 2 * np.pi * s, 2 * np.pi * ds, 2 * np.pi * dds
        c, sn = np.cos(psi), np.sin(psi)
        p = p + rho * ((c - 1.0) * e1 + sn * e2)
        tangent, inward = -sn * e1 + c * e2, -(c * e1 + sn * e2)
        v = v + rho * dpsi * tangent
        a = a + rho * ddpsi * tangent + rho * dpsi**2 * inward
        k = _unit(self.rotation_axis)
        big = np.radians(self.rotation_angle)
        s1, ds1, dds1 = quintic(t, t_out, self.rotation_time)
        s2, ds2, dds2 = quintic(t, t_back, self.rotation_time)
        th, dth, ddth = big * (s1 - s2), big * (ds1 - ds2), big * (dds1 - dds2)
        R = pin.exp3(th * k) @ R0
        return Motion(p=p, R=R, v=v, w=dth * k, a=a, alpha=ddth * k)

    def push(self, t: float) -> tuple[float, float, float]:
        """(F, Ḟ, F̈): desired push on the environment (N) — none here."""
        return 0.0, 0.0, 0.0

    def scaled(self, s: float) -> Track:
        """The same moves s times as large (line, circle radius, rotation angle, start offset;
        the timing is kept)."""
        return dataclasses.replace(
            self,
            start_offset=tuple(s * float(x) for x in self.start_offset),
            line=tuple(s * float(x) for x in self.line),
            circle_radius=s * self.circle_radius,
            rotation_angle=s * self.rotation_angle,
        )

    def compressed(self, k: float = SHORT_TRACK) -> Track:
        """Every segment (rest, line, rest, circle, rest, rotation out, rest, back, rest) k
        times as long and its move k² times as large, so the reference's accelerations — what
        the position loop and the model's feedforward answer to — are the full track's, its
        speeds k times theirs. At the default k = 0.4 the track takes 4 s instead of 10: the
        closed-loop tests run every segment type at the real targets in that time."""
        if not 0.0 < k <= 1.0:
            raise ValueError(f"compression factor must be in (0, 1], got {k}")
        moves = self.scaled(k * k)
        return dataclasses.replace(
            moves,
            line_time=k * self.line_time,
            circle_time=k * self.circle_time,
            rotation_time=k * self.rotation_time,
            rest=k * self.rest,
        )

    def environment(self, system: SystemDescription, T0: np.ndarray):
        return None


@dataclass(frozen=True)
class Press:
    """Press the scale with ``force`` N; position control elsewhere, internal force zero."""

    name: ClassVar[str] = "press"
    force: float = 20.0
    """Desired push (N): f_e = (0, 0, −force) at the end of the ramp."""
    start_offset: Sequence[float] = (0.0, 0.0, 0.0)
    settle: float = 0.1
    """Rest at zero force before the ramp (s)."""
    ramp: float = 0.5
    """Quintic ramp of the push from 0 to ``force`` (s)."""
    hold: float = 2.4
    """Hold at ``force`` (s)."""
    stiffness: float = SCALE_STIFFNESS
    damping: float = SCALE_DAMPING

    @property
    def duration(self) -> float:
        return self.settle + self.ramp + self.hold

    def push(self, t: float) -> tuple[float, float, float]:
        s, ds, dds = quintic(t, self.settle, self.ramp)
        return self.force * s, self.force * ds, self.force * dds

    def scaled(self, s: float) -> Press:
        """The same with the start offset s times as large (the press itself does not move)."""
        return dataclasses.replace(
            self, start_offset=tuple(s * float(x) for x in self.start_offset)
        )

    def motion(self, t: float, T0: np.ndarray, environment=None) -> Motion:
        F, dF, ddF = self.push(t)
        k = self.stiffness
        m = _rest(T0[:3, 3], T0[:3, :3])
        ez = np.array([0.0, 0.0, 1.0])
        return dataclasses.replace(m, p=m.p - (F / k) * ez, v=-(dF / k) * ez, a=-(ddF / k) * ez)

    def environment(self, system: SystemDescription, T0: np.ndarray) -> Scale:
        p_e, _ = contact_kinematics(T0, np.zeros(6), system.contact.point)
        return Scale(
            height=float(p_e[2]),
            contact_point=np.array(system.contact.point),
            stiffness=self.stiffness,
            damping=self.damping,
        )


@dataclass(frozen=True)
class Surface:
    """Slide along z = z0 + A sin(2π(x − x0)/λ) keeping ``force`` N of contact, then stop."""

    name: ClassVar[str] = "surface"
    force: float = 9.8
    """Desired push (N, 1 kgf): f_e = (0, 0, −force)."""
    amplitude: float = 0.005
    """A (m)."""
    wavelength: float = 0.2
    """λ (m)."""
    travel: float = 0.2
    """Slide along +x (m, world): one wavelength by default."""
    start_offset: Sequence[float] = (-0.1, 0.0, 0.0)
    """Start of O_a relative to the home object pose: the slide is centred on it."""
    settle: float = 0.1
    ramp: float = 0.5
    dwell: float = 0.4
    """Rest at full force before sliding (s)."""
    slide_time: float = 4.0
    stop: float = 2.0
    """Rest after the slide (s): the settling the paper reports."""
    friction: float = 0.0
    """Coulomb coefficient μ of the surface."""
    roughness: Roughness | None = None
    """Roughness of the surface (None: smooth)."""
    stiffness: float = SURFACE_STIFFNESS
    damping: float = SURFACE_DAMPING

    @property
    def duration(self) -> float:
        return self.settle + self.ramp + self.dwell + self.slide_time + self.stop

    @property
    def slide_start(self) -> float:
        return self.settle + self.ramp + self.dwell

    def push(self, t: float) -> tuple[float, float, float]:
        s, ds, dds = quintic(t, self.settle, self.ramp)
        return self.force * s, self.force * ds, self.force * dds

    def scaled(self, s: float) -> Surface:
        """The same surface and slide s times as large (amplitude, wavelength, travel, start
        offset: the same slopes; the force and the timing are kept)."""
        return dataclasses.replace(
            self,
            start_offset=tuple(s * float(x) for x in self.start_offset),
            amplitude=s * self.amplitude,
            wavelength=s * self.wavelength,
            travel=s * self.travel,
        )

    def motion(self, t: float, T0: np.ndarray, environment: SinusoidalSurface) -> Motion:
        F, dF, ddF = self.push(t)
        k = self.stiffness
        s, ds, dds = quintic(t, self.slide_start, self.slide_time)
        x, dx, ddx = self.travel * s, self.travel * ds, self.travel * dds
        p0 = T0[:3, 3]
        x_e0 = environment.x0  # O_e's x at the start (see ``environment``)
        h0 = environment.profile(x_e0, rough=False)[0]
        h, dh, ddh = environment.profile(x_e0 + x, rough=False)
        p = p0 + np.array([x, 0.0, h - h0 - F / k])
        v = np.array([dx, 0.0, dh * dx - dF / k])
        a = np.array([ddx, 0.0, ddh * dx * dx + dh * ddx - ddF / k])
        m = _rest(p0, T0[:3, :3])
        return dataclasses.replace(m, p=p, v=v, a=a)

    def environment(self, system: SystemDescription, T0: np.ndarray) -> SinusoidalSurface:
        p_e, _ = contact_kinematics(T0, np.zeros(6), system.contact.point)
        surf = SinusoidalSurface(
            z0=float(p_e[2]),
            amplitude=self.amplitude,
            wavelength=self.wavelength,
            x0=float(p_e[0]),
            contact_point=np.array(system.contact.point),
            stiffness=self.stiffness,
            damping=self.damping,
            friction=self.friction,
            roughness=self.roughness,
        )
        # Touch at the start: h(x_e0) = z_e0 also with the roughness' offset there.
        offset = surf.height(float(p_e[0])) - float(p_e[2])
        return dataclasses.replace(surf, z0=float(p_e[2]) - offset)


EXPERIMENTS: dict[str, type] = {"track": Track, "press": Press, "surface": Surface}

MOVE_SCALES = (1.0, 0.75, 0.5, 0.35, 0.25)
"""The scales ``reachable`` tries, in order, on the paper's moves."""


class PathError(ValueError):
    """No scale of an experiment's moves keeps its path reachable on a system."""


def experiment_by_name(name: str, **overrides):
    """The config ``name`` ("track", "press", "surface") with fields overridden."""
    try:
        cls = EXPERIMENTS[name]
    except KeyError:
        raise ValueError(f"unknown experiment {name!r}; known: {sorted(EXPERIMENTS)}") from None
    return cls(**overrides)


# --------------------------------------------------------------------------------------------
# A config bound to a system


@dataclass(frozen=True)
class PathCheck:
    """Inverse kinematics along an experiment's reference."""

    t: np.ndarray
    """(N,) sample times."""
    theta: np.ndarray
    """(N, n) joint positions."""
    min_singular: np.ndarray
    """(N, r) smallest singular value of each hand Jacobian."""
    limit_margin: np.ndarray
    """(N, r) smallest distance (rad) of each arm's joints from their limits."""
    speed_ratio: np.ndarray
    """(N, r) the largest |θ̇_j| / velocity_j of each arm's joints (0 where no limit is
    given)."""
    error: str | None = None
    """The inverse kinematics' failure, if any (the arrays then end before it)."""

    @property
    def ok(self) -> bool:
        return (
            self.error is None
            and bool(np.all(self.min_singular > MIN_SINGULAR))
            and bool(np.all(self.limit_margin > 0.0))
            and bool(np.all(self.speed_ratio <= SPEED_FRACTION))
        )


class Scenario:
    """An experiment config bound to a system: start pose, environment, references."""

    def __init__(self, system: SystemDescription, experiment):
        if isinstance(experiment, str):
            experiment = experiment_by_name(experiment)
        self.system = system
        self.experiment = experiment
        T0 = home_object_pose(system).copy()
        T0[:3, 3] += np.asarray(experiment.start_offset, dtype=float)
        self.T0 = T0
        """(4, 4) start pose of the object."""
        self.environment = experiment.environment(system, T0)
        """The environment (Scale, SinusoidalSurface or None)."""

    @property
    def name(self) -> str:
        return self.experiment.name

    @property
    def duration(self) -> float:
        return self.experiment.duration

    def motion(self, t: float) -> Motion:
        return self.experiment.motion(t, self.T0, self.environment)

    def desired_f_e(self, t: float) -> np.ndarray:
        """(6,) f_e desired: the object on the environment at O_e, (0, 0, −F(t), 0, 0, 0)."""
        return np.array([0.0, 0.0, -self.experiment.push(t)[0], 0.0, 0.0, 0.0])

    def references(self, t: float) -> References:
        m = self.motion(t)
        r = self.system.r
        pad = np.zeros(6 * (r - 1))
        return References(
            z_d=np.concatenate([m.p, pin.log3(m.R), pad]),
            u_d=np.concatenate([m.v, m.w, pad]),
            du_d=np.concatenate([m.a, m.alpha, pad]),
            h_d=np.concatenate([self.desired_f_e(t), pad]),
        )

    def reference_path(self, samples: int = 400):
        """The joint path of the reference (``control.tracking.ReferencePath``): inverse
        kinematics at ``samples`` times (each from the previous solution, as
        ``check_path``), θ̇ from the object's twist, θ̈ = J⁺ (ṡ_h − J̇ θ̇) from its acceleration
        (the hand's: a + α × ρ + ω × (ω × ρ), ρ = O_h − O_a). Raises InverseKinematicsError
        where the path leaves the arms' reach (``reachable`` scales the moves first)."""
        from ..control.tracking import ReferencePath

        refs = [ArmReference(m.arm) for m in self.system.arms]
        r = self.system.r
        ts = np.linspace(0.0, self.duration, samples)
        q, qd, qdd = ([[] for _ in range(r)] for _ in range(3))
        pose, twist, acc, q_prev = [], [], [], None
        p0, R0 = self.T0[:3, 3], self.T0[:3, :3]
        for t in ts:
            m = self.motion(float(t))
            pose.append(np.r_[m.p - p0, pin.log3(m.R @ R0.T)])
            twist.append(np.r_[m.v, m.w])
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = m.R, m.p
            st = state_from_object(self.system, T, np.r_[m.v, m.w], q_start=q_prev)
            q_prev = st.q
            acc.append(np.r_[m.a, m.alpha])
            for i, (mount, ref) in enumerate(zip(self.system.arms, refs, strict=True)):
                qi, qdi = self.system.split(st.q)[i], self.system.split(st.qd)[i]
                Rb = mount.base[:3, :3]
                R2 = np.kron(np.eye(2), Rb)
                rho = Rb @ ref.fk(qi)[:3, 3] + mount.base[:3, 3] - m.p
                a_h = m.a + np.cross(m.alpha, rho) + np.cross(m.w, np.cross(m.w, rho))
                rhs = np.r_[a_h, m.alpha] - R2 @ ref.Jdot_qdot(qi, qdi)
                q[i].append(qi)
                qd[i].append(qdi)
                qdd[i].append(np.linalg.pinv(R2 @ ref.jacobian(qi)) @ rhs)
        return ReferencePath(
            t=ts,
            q=tuple(np.array(x) for x in q),
            qd=tuple(np.array(x) for x in qd),
            qdd=tuple(np.array(x) for x in qdd),
            object_pose=np.array(pose),
            object_twist=np.array(twist),
            object_acc=np.array(acc),
        )

    def start_state(self) -> ClosedChainState:
        """The consistent state at the start pose with the object at rest."""
        return state_from_object(self.system, self.T0, np.zeros(6))

    def check_path(self, samples: int = 200) -> PathCheck:
        """IK at ``samples`` times over [0, duration] along the reference (each from the
        previous solution)."""
        refs = [ArmReference(m.arm) for m in self.system.arms]
        ts, thetas, sing, margin, speed = [], [], [], [], []
        q_prev, error = None, None
        for t in np.linspace(0.0, self.duration, samples):
            m = self.motion(float(t))
            try:
                st = state_from_object(self.system, m.T, m.twist, q_start=q_prev)
            except InverseKinematicsError as exc:
                error = f"t = {t:.3f} s: {exc}"
                break
            q_prev = st.q
            ts.append(t)
            thetas.append(st.q)
            row_s, row_m, row_v = [], [], []
            arms = zip(
                self.system.arms, refs, self.system.split(st.q), self.system.split(st.qd),
                strict=True,
            )  # fmt: skip
            for mount, ref, q, qd in arms:
                row_s.append(np.linalg.svd(ref.jacobian(q), compute_uv=False)[-1])
                row_m.append(float(np.min(np.minimum(q - mount.arm.lower, mount.arm.upper - q))))
                row_v.append(float(np.max(np.abs(qd) / np.asarray(mount.arm.velocity))))
            sing.append(row_s)
            margin.append(row_m)
            speed.append(row_v)
        r = self.system.r
        return PathCheck(
            t=np.array(ts),
            theta=np.array(thetas).reshape(-1, self.system.n),
            min_singular=np.array(sing).reshape(-1, r),
            limit_margin=np.array(margin).reshape(-1, r),
            speed_ratio=np.array(speed).reshape(-1, r),
            error=error,
        )


def reference_path(system: SystemDescription, experiment: str):
    """The joint path of ``experiment`` (a name) on ``system`` as a run follows it: its moves
    scaled by ``reachable``, then ``Scenario.reference_path``."""
    return Scenario(system, reachable(system, experiment)[0]).reference_path()


def reachable(
    system: SystemDescription,
    experiment,
    scales: Sequence[float] = MOVE_SCALES,
    samples: int = 200,
) -> tuple[object, float]:
    """(config, s): ``experiment`` (a config or its name) with its moves ``scaled`` by the
    first s of ``scales`` whose path from the home object pose passes ``Scenario.check_path``
    (inverse kinematics converging from sample to sample, every joint inside its limits and
    below ``SPEED_FRACTION`` of its speed limit, every hand Jacobian's smallest singular value
    above ``MIN_SINGULAR``). The presets take the
    paper's moves unscaled (s = 1). ``PathError`` (one line) when no scale passes."""
    if isinstance(experiment, str):
        experiment = experiment_by_name(experiment)
    last = None
    for s in scales:
        config = experiment if s == 1.0 else experiment.scaled(s)
        check = Scenario(system, config).check_path(samples)
        if check.ok:
            return config, float(s)
        last = check
    if last.error:
        why = last.error
    elif last.min_singular.size and last.min_singular.min() <= MIN_SINGULAR:
        why = (
            "a hand Jacobian's smallest singular value reaches "
            f"{float(last.min_singular.min()):.3f} (< {MIN_SINGULAR})"
        )
    elif last.limit_margin.size and last.limit_margin.min() <= 0.0:
        why = "a joint leaves its limits"
    else:
        why = (
            f"a joint's reference speed reaches {float(last.speed_ratio.max()):.0%} of its limit "
            f"(> {SPEED_FRACTION:.0%})"
        )
    raise PathError(
        f"{experiment.name} is out of reach on {system.name} even with its moves scaled by "
        f"{scales[-1]:g} ({why})"
    )
