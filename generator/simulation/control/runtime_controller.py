"""The C runtime (runtime_c/, the paper's law (7)) as the controller of the simulated plant.

``RuntimeController(scenario, gains)`` is a callable ``controller(t, theta, dtheta, f_h) -> tau``
for ``experiments.harness.run_cell``: at every control sample it takes the scenario's references at
t, sets the contact frame, and calls one ``<prefix>_ctrl_step`` of the compiled runtime
(``generator.codegen.runtime_binding.Controller``) compiled with the system's generated folder
(``model_folder.folder_for``: the committed one of the dual PUMA, or the system's own). Everything
the law computes — z_c, u_c, h_c from the encoders and wrist sensors, Ψ, τ_p, τ_f, τ_m, saturation,
anti-windup — is the C code's; this module only feeds it.

What the adapter decides
    - Gains and selection: ``Gains`` (one per experiment; by default ``gain_rule``'s for the
      system), written into the runtime's parameter views before the run and committed
      (``ctrl_commit``).
    - Contact frame R_e (Σe in Σ0) and the contact-force reference, each step:
        * no environment or the scale: R_e = I (world; the scale's normal is world z);
        * the sinusoidal surface: Σe follows the NOMINAL (smooth) surface's normal at the
          contact point's x — z_e = n = (−h′, 0, 1)/√(1 + h′²), x_e = (1, 0, h′)/√(1 + h′²) the
          tangent, y_e = world y — with x the contact point O_e = p_a + R_a c of the previous
          step's measured pose (the reference's at the first step). The controller knows the
          surface's shape but not its roughness.
      h_d = [f_e desired; 0]: f_e is the object's wrench ON the environment, so pressing with
      F newtons along the normal n is f_e = −F n (the scenario's h_d, −F along world z, is
      exactly this for the scale). The runtime applies Ψ̄ = I − Ψ, i.e. only the Σe-z
      component of the force reference and error acts, and the position loop acts in the
      tangent plane (S_e = diag(1, 1, 0, 1, 1, 1) in Σe).
    - "Force terms off" (``force_terms=False``, the control experiment): K_f = K_i = K_v = 0
      and h_d = 0, so τ = τ_p + τ_m: the position PD on the object and the model's L, no force
      feedback and no force feedforward. The selection is left as configured, i.e. the
      internal wrench (S_i = 0) is then left to the model alone.

Joint torque sensing (``joint_torque=True``: a cell whose hardware has link-side joint torque
sensors, ``plant.hardware``): the runtime's joint torque loop (multiarm_runtime.h "Joint torque
sensing") at gain ``JTS_GAIN`` and cutoff ``JTS_CUTOFF_HZ``, with the description's rotor
inertias as ``jts_armature`` when the generated model has its rotors (manifest
``model_options.rotors``; 0 otherwise, and the loop then cancels the rotor's reaction too); the
controller then takes the sensors' reading as a fifth argument (``reads_joint_torque``). The
friction feedforward stays as configured: the loop estimates only what it misses.

Gains. ``gains.Gains`` (re-exported here with the tables ``GAINS`` and ``IDEAL_GAINS``,
designed on the dual PUMA; ``gains`` has their design notes) per experiment; by default
``gain_rule.default_gains`` derives them from the system and the profile (the tables
themselves for the dual PUMA).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...codegen.runtime_binding import Controller
from ..plant.environment import SinusoidalSurface
from ..plant.profile import PlantProfile
from .gain_rule import default_gains
from .gains import GAINS, IDEAL_GAINS, Gains, is_ideal
from .identification import TARE_SAMPLES
from .model_folder import folder_for


def surface_frame(surface: SinusoidalSurface, x: float) -> tuple[np.ndarray, np.ndarray]:
    """(R_e (3, 3), n (3,)): the nominal surface's tangent frame at world x (z_e = normal)."""
    _, dh, _ = surface.profile(x, rough=False)
    norm = math.sqrt(1.0 + dh * dh)
    t = np.array([1.0, 0.0, dh]) / norm
    n = np.array([-dh, 0.0, 1.0]) / norm
    return np.column_stack([t, np.array([0.0, 1.0, 0.0]), n]), n


@dataclass
class StepLog:
    """What the adapter recorded per control step (lists, one entry per call)."""

    t: list = field(default_factory=list)
    status: list = field(default_factory=list)
    h_c: list = field(default_factory=list)
    z_c: list = field(default_factory=list)
    R_e: list = field(default_factory=list)
    tau_f: list = field(default_factory=list)
    tau_d: list = field(default_factory=list)
    tau_fr: list = field(default_factory=list)
    tau_jts: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "ctrl_t": np.asarray(self.t),
            "ctrl_status": np.asarray(self.status),
            "h_c": np.asarray(self.h_c),
            "z_c": np.asarray(self.z_c),
            "R_e": np.asarray(self.R_e),
            "tau_f": np.asarray(self.tau_f),
            "tau_d": np.asarray(self.tau_d),
            "tau_fr": np.asarray(self.tau_fr),
            "tau_jts": np.asarray(self.tau_jts),
        }


JTS_GAIN = 0.5
"""K_T of the joint torque loop: half its bound (``jts_loop.GAIN_MAX`` = 1, where the loop alone
has a pole on the unit circle), a 6 dB margin as the observer's (``calibration_loop``). At the
bound the friction's damping, which the contact loop's gains rely on (docs/puma_cell.md), is
gone: the full press on modern hardware (Pinocchio, identified friction) held 8.9 N RMS at
K_T = 1 against 0.10 N at 0.5 and 0.21 N without the loop."""
JTS_CUTOFF_HZ = 20.0
"""Hz: the joint torque loop's filter. Its noise is the rotor share of the differenced encoder
velocity (at 1e-5 rad and 1 ms about 2π f_c · 2.6e-3 rad/s, 0.33 rad/s² at 20 Hz: 0.75 N m on
the PUMA's shoulder rotor of 2.3 kg m²), which grows with the cutoff, against the lag with
which it follows the friction. Measured on the dual PUMA's short track, modern hardware
(internal force RMS): Pinocchio, the description's friction (half the plant's) 1.35 / 0.85 /
2.12 N at 10 / 30 / 100 Hz, unstable at 300; identified friction 0.47 / 0.69 / 1.77 N at
10 / 30 / 100 Hz (0.42 without the loop); MuJoCo, identified, 3.99 / 2.90 / 2.87 N at
10 / 20 / 30 Hz (5.89 without; 3.2 N m of internal moment at 30 Hz, a stick-slip cycle of the
wrists). 20 Hz is the knee on the MuJoCo plant's sticking friction, where the loop pays."""
FRICTION_KNOWLEDGE = ("described", "none")
"""What the runtime's friction compensation starts from: the description's friction (the
default; the friction identification refines it) or none (compensation off)."""


def described_friction(system) -> dict[str, np.ndarray]:
    """The runtime's friction parameters from a system description (the controller's prior):
    fr_viscous, fr_coulomb_pos, fr_coulomb_neg, every arm's joints in order."""
    joints = [j for mount in system.arms for j in mount.arm.joints]
    return {
        "fr_viscous": np.array([j.viscous for j in joints], dtype=float),
        "fr_coulomb_pos": np.array([j.coulomb[0] for j in joints], dtype=float),
        "fr_coulomb_neg": np.array([j.coulomb[1] for j in joints], dtype=float),
    }


def model_armature(system, manifest: dict) -> np.ndarray:
    """The rotor inertias (n,) the generated model's D includes: the description's armature
    when the folder was generated with its rotors (manifest ``model_options.rotors``), else 0."""
    rotors = bool(manifest.get("model_options", {}).get("rotors", True))
    joints = [j for mount in system.arms for j in mount.arm.joints]
    return np.array([float(j.armature) if rotors else 0.0 for j in joints])


class RuntimeController:
    """The C runtime as ``controller(t, theta, dtheta, f_h) -> tau`` for
    ``experiments.harness.run_cell``.

    scenario: the ``experiments.scenarios.Scenario`` whose references it follows; gains: a ``Gains``
    (default ``gain_rule``'s for the scenario's system on the nominal realistic cell, ``GAINS`` for
    the dual PUMA); force_terms: False for the control experiment (K_f = K_i = K_v = 0, h_d = 0);
    follow_normal: on the sinusoidal surface, turn Σe with the nominal normal (False: Σe = Σ0);
    generated / precision: the generated folder the runtime is compiled with (default and checks:
    ``model_folder.folder_for``; a folder of another system raises
    ``model_folder.GeneratedFolderError``); dt: the sample period written into the runtime (must
    equal ``run``'s dt_ctrl); joint_torque: the joint torque loop on (module docstring);
    friction_width: the width w of the Coulomb compensation T_c tanh(v/w), ``fr_width`` (None:
    the runtime's own default, 0.05 rad/s). It should be the joints' own (a simulated cell
    passes its plant's, ``plant.friction_law_width``): compensating near-dry friction with 0.05,
    or the Pinocchio plant's default tanh with a sharp width, quadruples the internal force of
    the dual PUMA's track (docs/puma_cell.md, "The friction's shape").

    Attributes: ctrl (its own runtime_binding.Controller: parameters, integral and fault state;
    the library is compiled once per folder and cached), log (StepLog), faults (steps whose
    return code was not OK), friction_width (the fr_width written into ctrl, rad/s).
    """

    def __init__(
        self,
        scenario,
        gains: Gains | None = None,
        *,
        force_terms: bool = True,
        follow_normal: bool = True,
        generated: str | Path | None = None,
        precision: str | None = None,
        dt: float = 0.007,
        log: bool = True,
        actuation_delay: int = 0,
        friction: str = "described",
        joint_torque: bool = False,
        friction_width: float | None = None,
    ):
        self.scenario = scenario
        if gains is None:  # the rule's gains for the nominal realistic cell
            gains = default_gains(scenario.name, PlantProfile.realistic(), scenario.system)
        self.gains = gains if force_terms else gains.without_force_terms()
        self.force_terms = force_terms
        self.follow_normal = follow_normal
        self.generated = folder_for(scenario.system, generated)  # checked against the system
        self.ctrl = Controller(self.generated, precision)  # its own C struct (compiled, cached)
        self.actuation_delay = int(actuation_delay)
        if friction not in FRICTION_KNOWLEDGE:
            raise ValueError(f"friction must be one of {FRICTION_KNOWLEDGE}, got {friction!r}")
        self.friction = friction
        self.reads_joint_torque = bool(joint_torque)
        self._configure(dt, friction_width)
        self.friction_width = float(self.ctrl.fr_width)
        self.log = StepLog() if log else None
        self.faults = 0
        self.tare_samples = 0
        self._c = np.asarray(scenario.system.contact.point, dtype=float)
        self._last_p_e: np.ndarray | None = None

    def _configure(self, dt: float, friction_width: float | None) -> None:
        c, g, r = self.ctrl, self.gains, self.scenario.system.r
        for name, vec in g.vectors(r).items():
            setattr(c, name, vec)
        c.s_e = np.asarray(g.s_e, dtype=np.int32)
        c.s_i = np.tile(np.asarray(g.s_i, dtype=np.int32), r - 1)
        c.ff_force_dirs = int(g.ff_force_dirs)
        c.integral_max = g.integral_max
        c.f_h_cutoff = np.full(6 * r, float(g.filter_hz))
        c.dob_cutoff = float(g.dob_hz)
        c.dob_delay = self.actuation_delay  # a real cell knows its own computation delay
        n = self.scenario.system.n
        c.ns_kp, c.ns_kd = np.full(n, float(g.ns_kp)), np.full(n, float(g.ns_kd))
        c.ns_home = np.asarray(self.scenario.system.home, dtype=float)
        c.dt = dt
        c.u_lag = float(g.velocity_lag)
        c.R_e = np.eye(3)
        if self.friction == "described":
            for name, value in described_friction(self.scenario.system).items():
                setattr(c, name, value)
        if friction_width is not None:
            c.fr_width = float(friction_width)
        if self.reads_joint_torque:
            c.jts_gain, c.jts_cutoff = JTS_GAIN, JTS_CUTOFF_HZ
            c.jts_armature = model_armature(self.scenario.system, self.ctrl.manifest)
        c.check()

    def tare(self, sensors, count: int = TARE_SAMPLES) -> np.ndarray:
        """Zero the wrist sensors before the grasp: ``count`` readings with nothing held
        (``sensors.samples_unloaded``, bias + noise), expected wrench zero, averaged by the
        runtime's tare routine into ``f_h_bias``. Returns the bias it found."""
        rc = self.ctrl.tare(sensors.samples_unloaded(count))
        if rc != 0:
            raise RuntimeError(f"tare failed with code {rc}")
        self.tare_samples = count
        return np.array(self.ctrl.f_h_bias)

    def contact_frame(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R_e, n): the contact frame and the direction of the desired push at t."""
        env = self.scenario.environment
        if isinstance(env, SinusoidalSurface) and self.follow_normal:
            if self._last_p_e is None:
                m = self.scenario.motion(t)
                x = float((m.p + m.R @ self._c)[0])
            else:
                x = float(self._last_p_e[0])
            return surface_frame(env, x)
        return np.eye(3), np.array([0.0, 0.0, 1.0])

    def __call__(
        self,
        t: float,
        theta: np.ndarray,
        dtheta: np.ndarray,
        f_h: np.ndarray,
        tau_s: np.ndarray | None = None,
    ) -> np.ndarray:
        ref = self.scenario.references(t)
        R_e, n = self.contact_frame(t)
        self.ctrl.set_contact_frame(R_e)  # checked and committed (a refusal faults the step)
        h_d = np.zeros_like(ref.h_d)
        if self.force_terms:
            F = self.scenario.experiment.push(t)[0]
            h_d[:3] = -F * n  # the object's force ON the environment, pushing along −n
        if self.reads_joint_torque:
            if tau_s is None:
                raise ValueError("joint torque sensing is on: the step needs tau_s")
            out = self.ctrl.step(theta, dtheta, f_h, ref.z_d, ref.u_d, ref.du_d, h_d, tau_s=tau_s)
        else:  # the step of before (wrappers of it keep its signature)
            out = self.ctrl.step(theta, dtheta, f_h, ref.z_d, ref.u_d, ref.du_d, h_d)
        if out["rc"] != 0:
            self.faults += 1
        z_c = out["z_c"]
        self._last_p_e = z_c[:3] + out["R_a"] @ self._c
        if self.log is not None:
            lg = self.log
            lg.t.append(t)
            lg.status.append(out["status"])
            lg.h_c.append(out["h_c"])
            lg.z_c.append(z_c)
            lg.R_e.append(R_e.copy())
            lg.tau_f.append(out["tau_f"])
            lg.tau_d.append(out["tau_d"])
            lg.tau_fr.append(out["tau_fr"])
            lg.tau_jts.append(out["tau_jts"])
        return out["tau"]


__all__ = [
    "GAINS",
    "IDEAL_GAINS",
    "Gains",
    "RuntimeController",
    "JTS_CUTOFF_HZ",
    "JTS_GAIN",
    "StepLog",
    "default_gains",
    "model_armature",
    "is_ideal",
    "surface_frame",
]
