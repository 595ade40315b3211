"""The runtime's gains and selection per experiment, and the tables designed on the dual PUMA.

``Gains`` holds what ``runtime_controller.RuntimeController`` writes into the runtime's parameter
views for one experiment. ``GAINS`` (the shipped ones) and ``IDEAL_GAINS`` are tables by
experiment, designed and measured on the paper's dual PUMA 560 rod; ``gain_rule`` derives the
gains of any other system from them (and gives these tables back for the dual PUMA).

Two sets of gains. ``GAINS``, the shipped ones, are designed for a realistic cell (section
"Gains on a realistic cell" below); ``IDEAL_GAINS`` are the gains tuned on the ideal plant
(rigid grasps, perfect sensors, no delay), kept as the reference of the ideal profile: they
diverge on a realistic cell (tests/test_realistic_loop.py). ``gain_rule.default_gains`` picks
by profile and adapts them to the system.

Gains on a realistic cell (``GAINS``; the loops in ``force_loop``, their margins in
results/gains/)
    - The grasp compliance (a wrist sensor and gripper: 1e6 N/m, 1e4 N m/rad) puts the hands'
      grasp modes at 158-485 rad/s, at and above the 449 rad/s Nyquist rate of the 7 ms loop,
      lightly damped; with two samples of latency the internal PI must stay far below them:
      K_f 0.1, K_i 30 s⁻¹ on the internal forces, K_i 5 s⁻¹ on the moments (GM 9.1 dB, PM 64°
      at two samples), wrist filter 10 Hz (first order).
    - Contact: feedforward of h_d with the identified payload (``identification``), K_f 0.1 and
      K_v 300 N s/m; no integral. On the simulated cell a contact integral as small as
      K_i 2 s⁻¹, or K_v ≥ 600 N s/m, excited the hands-on-scale mode (23 rad/s, ζ ≈ 0.1) and
      the grasp modes (contact RMS 5-50 N), which the linear analysis (which predicted margins
      for K_i 40, K_v 1500) did not capture. Without the integral, the mean contact error rests
      on the identified payload: 0.3 kg of payload error is 2.9 N.
    - Position: K_p 400 s⁻², K_d 40 s⁻¹ (ω_n 20 rad/s, ζ 1; GM 7.0 dB, PM 33° at two
      samples, the velocity estimated as the profile's encoders do: backward difference and a
      5 ms low-pass). Until C API 6's release this was K_p 600, K_d 50, sized with a loop
      model that left the low-pass out (6.4 dB / 35° there; 4.7 dB / 23° with it, below the
      6 dB / 30° floor). The cell's joint friction (twice the description's, not in the
      generated model) is removed by the runtime's joint disturbance observer (10 Hz): without
      it, friction left 8-17 mm RMS at K_p 300-900; with it 0.5-0.6 mm at K_p 600 and
      0.72 mm (MuJoCo 0.92 mm) at K_p 400.
    - Friction (C API 7): the runtime compensates the joints' friction at the reference joint
      velocity, identified before the run by a calibration motion
      (``experiments.calibration``), and the observer is a residual estimator at 3 Hz
      (measured on the full track and press, friction × 2, identified: Pinocchio 1 Hz
      0.24 mm / 1.29 N / 0.175 N m, press RMS 0.43 N; 3 Hz 0.24 mm / 1.43 N / 0.189 N m;
      10 Hz 2.09 N / 0.27 N m, press 0.45 N; MuJoCo 1 Hz 1.29 mm, 3 Hz 0.86 mm, 10 Hz 0.52 mm,
      its internal force 5.1-5.5 N at all three: not friction, see docs/puma_cell.md). The
      paragraph below is the cell before it (observer 10 Hz, friction unknown to the law).
    - What remained before C API 7: the internal wrench (3.5 N / 0.50 N m RMS over the track;
      targets 1 N /
      0.1 N m), made by the plant's Coulomb friction (docs/puma_cell.md, measured one effect
      at a time by ``attribution``): without it the PUMA meets both targets with the observer
      off or at 1 Hz (0.46 N / 0.078 N m). With it, (1) its reversals and motion onsets step
      the joint torques faster than the ~5 Hz internal loop rejects, (2) the 10 Hz observer
      that cancels them for the position adds its own per-arm acceleration-estimate noise,
      which is internal by construction (2.3 N / 0.57 N m without any friction), and (3) at
      rest the friction's steep zero crossing makes the joints a damper the model lacks, so
      K_d times the quantised encoders' velocity noise squeezes the rod (1.3 N / 0.20 N m with
      the observer off; 0.49 N with the translational K_d off). A feedforward of the friction
      law on the reference velocity, observer variants, velocity estimators, a larger moment
      integral and lower K_p were measured (docs/puma_cell.md): none meets the moment target
      on either plant; the feedforward helps only where it knows the plant's friction near
      zero velocity, which no description gives, so the table is unchanged.

Gains on the ideal plant (``IDEAL_GAINS``; units of the runtime: the law works in
accelerations for the position part and in
wrenches for the force part, docs/model.md#hybrid-control-law-7)
    - position, Ψ directions: K_p (s⁻²) and K_d (s⁻¹) on the object's pose; ω_n = √K_p,
      ζ = K_d / (2 √K_p). With the model's H the error obeys ë + K_d ė + K_p e = d, d the
      acceleration equivalent of what the model misses. The generated model has no joint
      friction (manifest: friction "none"), the plant has the PUMA's (Coulomb up to 25 N m at
      the waist), so d is dominated by friction and the error by d/K_p: K_p = 4900 s⁻²
      (ω_n = 70 rad/s, ω_n·T = 0.49 at T = 7 ms) with ζ = 1 (K_d = 140 s⁻¹).
    - internal wrench (S_i = 0, force controlled in full): the hands' internal wrench responds
      to torque algebraically (rigid grasp, no internal motion), so with the sample delay the
      loop f_{k+1} = d − K_f f_k − K_i T Σ f is z² + (K_f + K_i T − 1) z − K_f = 0: stable for
      |K_f| < 1, 0 < K_i T < 2 − 2 K_f. K_f = 0, K_i = 200 s⁻¹ (K_i T = 1.4, poles 0 and −0.4)
      leaves the step-to-step change of the friction disturbance divided by K_i T.
      K_f ≥ 1 is unstable here (the runtime's default K_f = 1 sits on the limit; measured on
      the track with K_i = 20 s⁻¹: K_f = 0.9 holds, 1.1 diverges; K_i T = 1.89 holds, 2.1
      diverges).
    - contact force (Ψ̄ directions of Σe: world z for the scale, the normal on the surface):
      K_f = 2, K_i = 200 s⁻¹, K_v = 3000 N s/m. The environment is stiff (k = 2e4 N/m,
      c = 200 N s/m) and the joint friction the model misses acts on the pushing direction
      too, so the integral does the steady work (K_i ≥ ~150 s⁻¹ keeps |F_n − 9.8| < 0.3 N
      while sliding; 100 s⁻¹ gives 0.43 N) and K_v — damping relative to the reference
      velocity of the nominal surface — is what keeps the loop stable against the 7 ms delay
      and the rough surface: on the rough surface K_v ≤ 600 N s/m loses contact and limit-
      cycles (or diverges) for most K_f, K_i; K_v ≥ 1200 N s/m never lost contact in the
      scan. The upper limit, on the smooth surface (Σe tilted by up to 9°, where the arms'
      smaller inertia along the rod enters): K_v = 6000 stable, 8000 unstable; 3000 keeps a
      factor 2. K_f from 0.5 to 4 changes little (the proportional path matters less than the
      integral and K_v here; the press's largest error, 0.25 N on the ramp, is the same at
      K_f = 1 and 2); K_f = 2 is in the middle of that range.
    - Measured with these gains (full runs, no sensor noise): track 0.40 mm / 0.041° /
      0.40 N / 0.039 N m RMS; press |F_n − 20| ≤ 0.005 N after 1 s; smooth surface
      |F_n − 9.8| ≤ 0.21 N while sliding; rough surface ≤ 6.7 N while sliding, 0.012 N at rest.
      With the wrist noise of ``cli.NOISE`` (σ 0.1 N) the high internal gain lets 0.54-0.72 N
      RMS through to the internal force: the internal targets hold without noise only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Gains:
    """Gains and selection of the runtime for one experiment (written into its parameter views).

    Each pair is (translational, rotational): the same value on the three world components of
    that 3-block, so the gains do not depend on how Σe is turned (Ψ and Ψ̄ select afterwards).
    Object block (the first 6 of each 6r-vector):
        kp (s⁻²), kd (s⁻¹): PD on the object's pose, active in the Ψ directions;
        kf (–), ki (s⁻¹), kv (N s/m, N m s/rad): PID with velocity damping on the contact
        wrench f_e, active in the Ψ̄ directions (none when S_e is all ones).
    Internal block (the other 6(r−1)): kf_internal (–), ki_internal (s⁻¹) on the internal
    wrench f_r (S_i = 0: wholly force controlled); kv_internal on the internal velocity (zero
    for a rigid grasp).
    s_e: S_e in Σe (1 = position controlled). s_i: S_i in Σa.
    integral_max: the runtime's anti-windup clamp on ∫(h_d − h_c) dt (N s, N m s).
    """

    kp: tuple[float, float] = (4900.0, 4900.0)
    kd: tuple[float, float] = (140.0, 140.0)
    kf: tuple[float, float] = (0.0, 0.0)
    ki: tuple[float, float] = (0.0, 0.0)
    kv: tuple[float, float] = (0.0, 0.0)
    kf_internal: tuple[float, float] = (0.0, 0.0)
    ki_internal: tuple[float, float] = (200.0, 200.0)
    kv_internal: tuple[float, float] = (0.0, 0.0)
    s_e: tuple[int, ...] = (1, 1, 0, 1, 1, 1)
    s_i: tuple[int, ...] = (0, 0, 0, 0, 0, 0)
    integral_max: float = 50.0
    ki_z: tuple[float, float] = (0.0, 0.0)
    """K_iz (s⁻³; translational, rotational): the pose integral on the object's Ψ e_z
    (multiarm_runtime.h "Pose integral"; the runtime's ``ki_z``, object block only); 0 = off."""
    filter_hz: float = 0.0
    """Cutoff (Hz) of the runtime's first-order filter on every wrist-wrench component
    (``f_h_cutoff``); 0 = unfiltered."""
    dob_hz: float = 0.0
    """Cutoff (Hz) of the runtime's joint disturbance observer (``dob_cutoff``); 0 = off."""
    ns_kp: float = 0.0
    """Null-space posture stiffness (1/s², every joint; the runtime's ``ns_kp``) towards the
    system's home: it acts only in a redundant arm's self-motion
    (docs/model.md#null-space-posture-term); 0 = off."""
    ns_kd: float = 0.0
    """Null-space posture damping (1/s; the runtime's ``ns_kd``); 0 = off."""
    ff_force_dirs: bool = False
    """The reference acceleration in the force-controlled directions too (the runtime's
    ``ff_force_dirs``, multiarm_runtime.h "Reference acceleration in the force-controlled
    directions"): the inertial force of a path planned on the environment's nominal shape. On
    for the surface, whose reference follows the nominal sinusoid; False: the paper's law."""
    velocity_lag: float = 0.0
    """s: the measured velocity's lag e_u allows for (the runtime's ``u_lag``, multiarm_runtime.h
    "Velocity lag": e_u = u_d − u_lag u̇_d − u_c); 0: the paper's e_u. ``synthesis`` sets it to
    the encoders' estimator's lag (``plant.hardware.velocity_lag``)."""
    note: str = ""

    def vectors(self, r: int) -> dict[str, np.ndarray]:
        """The runtime's 6r-vectors kp, kd, kf, ki, kv, ki_z (ki_z zero on the internal
        blocks)."""

        def block(pair):
            return np.repeat(np.asarray(pair, dtype=float), 3)

        out = {}
        for name in ("kp", "kd", "kf", "ki", "kv", "ki_z"):
            internal = getattr(self, f"{name}_internal", (0.0, 0.0))
            out[name] = np.concatenate([block(getattr(self, name))] + [block(internal)] * (r - 1))
        return out

    def without_force_terms(self) -> Gains:
        """The same with K_f = K_i = K_v = 0 everywhere (the control experiment)."""
        z = (0.0, 0.0)
        return replace(
            self,
            kf=z,
            ki=z,
            kv=z,
            kf_internal=z,
            ki_internal=z,
            kv_internal=z,
            note=(self.note + " [force terms off]").strip(),
        )


IDEAL_GAINS: dict[str, Gains] = {
    "track": Gains(
        s_e=(1, 1, 1, 1, 1, 1),
        note="free object: all six object directions position controlled (S_e = I), the "
        "internal wrench force controlled (PI, K_i T = 1.4)",
    ),
    "press": Gains(
        kf=(2.0, 0.0),
        ki=(200.0, 0.0),
        kv=(3000.0, 0.0),
        note="S_e = diag(1,1,0,1,1,1) in Σe = Σ0: PID on f_e,z with K_v damping",
    ),
    "surface": Gains(
        kf=(2.0, 0.0),
        ki=(200.0, 0.0),
        kv=(3000.0, 0.0),
        ff_force_dirs=True,
        note="S_e = diag(1,1,0,1,1,1) in Σe along the nominal surface normal; the path's "
        "acceleration along the normal fed forward",
    ),
}
"""The gains tuned on the ideal plant (rigid grasps, perfect sensors, no delay; the module
docstring): the reference figures of the ideal profile. They diverge on a realistic cell."""

_REALISTIC = dict(
    kp=(400.0, 400.0),
    kd=(40.0, 40.0),
    kf_internal=(0.1, 0.0),
    ki_internal=(30.0, 5.0),
    filter_hz=10.0,
    dob_hz=3.0,
)

GAINS: dict[str, Gains] = {
    "track": Gains(
        s_e=(1, 1, 1, 1, 1, 1),
        **_REALISTIC,
        note="realistic cell: all six object directions position controlled, the internal "
        "wrench force controlled (PI designed for the grasp compliance and delay), wrist "
        "filter 10 Hz, joint disturbance observer 3 Hz (a residual estimator: the runtime "
        "compensates the identified friction)",
    ),
    "press": Gains(
        kf=(0.1, 0.0),
        ki=(0.0, 0.0),
        kv=(300.0, 0.0),
        **_REALISTIC,
        note="realistic cell: f_e,z by feedforward of h_d with the identified payload, K_f 0.1 "
        "and K_v damping; no contact integral (it excited the hands-on-scale mode)",
    ),
    "surface": Gains(
        kf=(0.1, 0.0),
        ki=(0.0, 0.0),
        kv=(300.0, 0.0),
        ff_force_dirs=True,
        **_REALISTIC,
        note="realistic cell: as press, Σe along the nominal surface normal, the path's "
        "acceleration along the normal fed forward",
    ),
}
"""The shipped gains (the realistic cell; see the module docstring "Gains on a realistic
cell" and ``force_loop`` for their margins)."""


FRICTION = ("identified", "described", "exact", "none")
"""What the runtime knows of the joints' friction (``experiments.closed_loop.prepare``):
identified by the calibration motion (its prior the description's), the description's, the
plant's true friction (a reference no real cell has), or none (compensation off)."""


def is_ideal(profile) -> bool:
    """Whether ``profile`` is the ideal plant (None or a profile named "ideal")."""
    return profile is None or profile.name == "ideal"


def table(profile=None) -> dict[str, Gains]:
    """``IDEAL_GAINS`` on the ideal profile (None or a profile named "ideal"), ``GAINS`` on any
    other."""
    return IDEAL_GAINS if is_ideal(profile) else GAINS


__all__ = ["FRICTION", "GAINS", "IDEAL_GAINS", "Gains", "is_ideal", "table"]
