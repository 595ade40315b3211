"""The simulated plant: Pinocchio's closed chain of r arms rigidly holding a free-flying object.

Model
    ``generator.reference.closed_chain.ClosedChain`` builds the model (arms first with their rotor
    inertia G² J_m in ``model.armature``, then the object as a free-flyer whose frame is Σa at
    its centre of mass); the plant takes its ``pin.Model`` and its constraint geometry (a
    CONTACT_6D ``RigidConstraintModel`` per arm between (hand · grasp_i) on the arm's last
    joint and Σa on the object, ReferenceFrame.LOCAL), and owns its own constraint models,
    datas and ``pin.Data``, with Baumgarte stabilisation switched on.

    Configuration q = [θ; p_a; quat(R_a) (x y z w)] (n + 7), velocity
    v = [θ̇; R_aᵀ v_a; R_aᵀ ω_a] (n + 6; the free-flyer twist is in the body frame).

Forces on the generalised coordinates (what ``constraintDynamics`` is given)
    - arms: τ − τ_fric(θ̇), τ the commanded torque. τ_fric is each joint's friction (the term
      the arm's E adds, docs/model.md#arm-dynamics): viscous·θ̇ + smoothed Coulomb
      Tc+ · tanh(max(θ̇, 0)/w) − Tc− · tanh(min(θ̇, 0)/w), from the joint fields
      ``Joint.viscous`` and ``Joint.coulomb`` (joint side, already multiplied by the gear ratio),
      w = ``COULOMB_WIDTH`` (the same smoothing as ``reference.friction_torque``).
    - object: the generalised force of the environment's wrench (the environment applies w_env
      = [F; M about O_e] at the contact point O_e; the free-flyer takes the body-frame wrench
      [R_aᵀ F; R_aᵀ (M + (O_e − O_a) × F)], as ``ClosedChain.environment_generalized_force``).
      ``constraintDynamics`` has no external-force argument, hence this.

Parts (one module each)
    ``rigid_grasp.RigidGrasp`` the 6D constraints (Baumgarte, the constraint forces the rigid
    wrist sensors read, the drift); ``grasp_springs.GraspSprings`` the compliant grasp (its
    spring–dampers, their Jacobians, their sensors); ``integrators`` the step (RK4, semi-
    implicit Euler, ROS2). This module holds the state, the forces on the generalised
    coordinates and the dispatch between those parts.

Torque limits (``torque_limit``, (n,) or None)
    The applied torque is clip(τ, −τ_max, τ_max) (``applied_torque``), everywhere the plant
    uses τ (dynamics and sensors).

Wrist sensors (``measure``)
    The hands' wrenches on the object from the constraint forces (``rigid_grasp``) or from the
    spring–dampers (``grasp_springs``), hand i's referred to O_hi in hand axes; what the C
    runtime reads. Optional Gaussian noise and a constant bias (``sensors.SensorNoise``) are
    added by the loop.

Link-side joint torques (``measure``'s ``joint_torque``, ``joint_torque``)
    τ_s = clip(τ) − τ_fric(θ̇) − armature ⊙ θ̈: the applied torque less the joint's friction
    (the term above) and the rotor's share of the acceleration the same solve gives (the rotor
    G² J_m sits on the motor side of the sensor, ``model.armature``). It equals the link-side
    inverse dynamics, RNEA of the links alone (armature zero) at (θ, θ̇, θ̈) plus J_iᵀ of the
    hand's wrench on the object (tests/test_joint_torque_sensing.py).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ...description.system import SystemDescription
from ...reference.closed_chain import ClosedChain
from .grasp_springs import GraspSprings
from .integrators import INTEGRATORS, JACOBIAN_INTERVAL, Ros2, euler_step, rk4_step, rk4_substeps
from .interface import Environment, Measurement, PlantInterface, cross3
from .rigid_grasp import SOLVER_ACCURACY, SOLVER_MAX_ITERATIONS, RigidGrasp
from .sensors import ForceSensors, SensorNoise

BAUMGARTE_KP = 1.0e4
"""Baumgarte position gain K_p, s⁻² (ω = 100 rad/s)."""
BAUMGARTE_KD = 200.0
"""Baumgarte velocity gain K_d = 2ω, s⁻¹ (critical damping)."""
COULOMB_WIDTH = 0.05
"""Velocity scale w (rad/s, m/s for prismatic joints) of the tanh smoothing of Coulomb friction.
The friction's slope at zero velocity, Tc/w, must keep the stiffness of the friction ODE within
the integrator's stability region at 1 ms: at the PUMA's waist Tc ≈ 25 N m over a joint inertia
≥ 0.78 kg m² gives at most 630 s⁻¹, i.e. 0.63 at h = 1 ms (RK4's real-axis limit is 2.78,
symplectic Euler's 2). At 0.05 rad/s the friction is 76 % of Tc."""


class Plant:
    """The closed chain of ``system`` as a simulated plant (see the module docstring).

    Keyword options:
        friction: joint friction on (default) or off.
        rotors: rotor inertia in ``model.armature`` (default on).
        gravity: the system's gravity (default) or none.
        baumgarte: (K_p, K_d) of the constraint stabilisation; (0, 0) switches it off.
        coulomb_width: w of the Coulomb smoothing.
        integrator: "rk4", "euler" or (compliant grasp only) "ros2"; default "rk4" for the
            rigid grasp, "ros2" for the compliant one.
        environment: an object with ``contact_point`` and ``wrench(T_a, s_a)``, or None.
        grasp: a ``profile.GraspCompliance`` (k_t, k_r, damping) for the compliant grasp, or
            None (default) for the rigid constraints.
        torque_limit: (n,) τ_max (clip of the applied torque), or None.

    Attributes: system (as simulated: gravity zeroed when ``gravity`` is False), chain (the
    ClosedChain the model comes from: its slices, frames and helpers), model, data,
    constraint_models, constraint_datas, environment, n, r, nq, nv.
    """

    def __init__(
        self,
        system: SystemDescription,
        *,
        friction: bool = True,
        rotors: bool = True,
        gravity: bool = True,
        baumgarte: tuple[float, float] = (BAUMGARTE_KP, BAUMGARTE_KD),
        coulomb_width: float = COULOMB_WIDTH,
        integrator: str | None = None,
        environment: Environment | None = None,
        grasp=None,
        torque_limit: Sequence[float] | np.ndarray | None = None,
    ):
        if integrator is None:
            integrator = "rk4" if grasp is None else "ros2"
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, not {integrator!r}")
        if integrator == "ros2" and grasp is None:
            raise ValueError(
                "integrator 'ros2' needs the compliant grasp (no constraint "
                "Jacobian is built for the rigid one)"
            )
        if not gravity:
            system = dataclasses.replace(system, gravity=np.zeros(3))
        self.system = system
        self.friction_on = friction
        self.integrator = integrator
        self.baumgarte = (float(baumgarte[0]), float(baumgarte[1]))
        self.coulomb_width = float(coulomb_width)
        self.environment = environment
        self.chain = ClosedChain(system, rotors=rotors)
        self.model = self.chain.model
        self.grasp = grasp
        self.compliant = grasp is not None
        self.springs: GraspSprings | None = None
        if self.compliant:
            # A private copy with the grasp frames G_i (the chain's datas keep its own model).
            self.model = pin.Model(self.chain.model)
            self.springs = GraspSprings(self.chain, self.model, grasp, system.object)
        self.data = self.model.createData()
        self._aux = self.model.createData()
        # The constraints exist for the compliant grasp too: ``drift`` measures the same frames.
        self.rigid = RigidGrasp(self.chain, self.model, self.data, self.baumgarte)
        self.n, self.r = system.n, system.r
        self.nq, self.nv = self.model.nq, self.model.nv
        self._ov = self.chain.object_v
        self._oq = self.chain.object_q
        joints = [j for m in system.arms for j in m.arm.joints]
        self._viscous = np.array([j.viscous for j in joints])
        self._tc_plus = np.array([j.coulomb[0] for j in joints])
        self._tc_minus = np.array([j.coulomb[1] for j in joints])
        self._last_w_env = np.zeros(6)
        self.step_drift = (0.0, 0.0)
        """(position m, rotation rad) violation at the start of the last ``step``."""
        # Hand frames' placements in their last joints (for the sensors).
        self._hand_in_joint = [self.model.frames[f].placement for f in self.chain.hand_frames]
        self.torque_limit = (
            None if torque_limit is None else np.asarray(torque_limit, dtype=float).reshape(self.n)
        )
        self.ros2 = Ros2(JACOBIAN_INTERVAL)
        self._rk4_substeps: dict[float, int] = {}
        """RK4 substeps per step length (``integrators.rk4_substeps``, at its first step)."""

    @property
    def constraint_models(self):
        """The grasps' ``pin.StdVec_RigidConstraintModel`` (``rigid_grasp``)."""
        return self.rigid.constraint_models

    @property
    def constraint_datas(self):
        """Their ``pin.StdVec_RigidConstraintData``."""
        return self.rigid.constraint_datas

    # ------------------------------------------------------------------------------ state
    def state(self, theta: np.ndarray, dtheta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full (q, v) of a closed-chain consistent arm state; the object's pose and twist are
        those arm 0 implies (``ClosedChain.full_state``); with the compliant grasp the object
        is lowered by the springs' static sag m_a g/(r k_t)."""
        q, v, _, _ = self.chain.full_state(theta, dtheta)
        if self.compliant:
            q[self._oq.start : self._oq.start + 3] += self.springs.static_sag(
                self.system.object, self.system.gravity, self.r
            )
        return q, v

    def theta(self, q: np.ndarray) -> np.ndarray:
        return q[: self._oq.start].copy()

    def dtheta(self, v: np.ndarray) -> np.ndarray:
        return v[: self._ov.start].copy()

    def object_pose(self, q: np.ndarray) -> np.ndarray:
        """T_a (4, 4) from the free-flyer configuration."""
        return pin.XYZQUATToSE3(q[self._oq]).homogeneous

    def object_quaternion(self, q: np.ndarray) -> np.ndarray:
        """(x, y, z, w) of the free-flyer configuration."""
        return q[self._oq][3:].copy()

    def object_twist(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """s_a = [v_a; ω_a], world axes, from the free-flyer's body-frame velocity."""
        R = pin.Quaternion(q[self._oq][3:]).matrix()
        vb = v[self._ov]
        return np.concatenate([R @ vb[:3], R @ vb[3:]])

    # ------------------------------------------------------------------------------ forces
    def friction(self, dtheta: np.ndarray) -> np.ndarray:
        """The friction term (n,) subtracted from the commanded torque (zero when off)."""
        if not self.friction_on:
            return np.zeros(self.n)
        # Tc+ tanh(max(θ̇, 0)/w) − Tc− tanh(min(θ̇, 0)/w), written with one tanh.
        return self._viscous * dtheta + np.tanh(dtheta / self.coulomb_width) * np.where(
            dtheta > 0.0, self._tc_plus, -self._tc_minus
        )

    def applied_torque(self, tau: np.ndarray) -> np.ndarray:
        """clip(τ, −τ_max, τ_max) with ``torque_limit`` (τ itself without one)."""
        tau = np.asarray(tau, dtype=float)
        if self.torque_limit is None:
            return tau
        return np.clip(tau, -self.torque_limit, self.torque_limit)

    def joint_torque(self, v: np.ndarray, tau: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ_s (n,): the link-side joint torques at velocity v under τ with accelerations a
        (n + 6, the solve's): clip(τ) − τ_fric(θ̇) − armature ⊙ θ̈ (module docstring)."""
        arms = slice(0, self._ov.start)
        return (
            self.applied_torque(tau)
            - self.friction(v[arms])
            - np.asarray(self.model.armature)[arms] * a[arms]
        )

    def friction_slope(self, dtheta: np.ndarray) -> np.ndarray:
        """∂τ_fric/∂θ̇ (n,) (the diagonal of the friction's damping)."""
        if not self.friction_on:
            return np.zeros(self.n)
        th = np.tanh(dtheta / self.coulomb_width)
        return self._viscous + (1.0 - th * th) / self.coulomb_width * np.where(
            dtheta > 0.0, self._tc_plus, -self._tc_minus
        )

    # ------------------------------------------------------------------------------ environment
    def environment_wrench(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(6,) the environment's wrench on the object at O_e, world axes (zero without one)."""
        return self._environment(q, v)[1]

    def _environment(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(free-flyer generalised force (6,), environment wrench at O_e (6,))."""
        if self.environment is None:
            return np.zeros(6), np.zeros(6)
        x = q[self._oq]
        R = pin.Quaternion(x[3:]).matrix()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, x[:3]
        vb = v[self._ov]
        w_env = np.asarray(
            self.environment.wrench(T, np.concatenate([R @ vb[:3], R @ vb[3:]])), dtype=float
        )
        F = w_env[:3]
        lever = R @ np.asarray(self.environment.contact_point, dtype=float)  # O_e − O_a
        M = w_env[3:] + cross3(lever, F)
        return np.concatenate([R.T @ F, R.T @ M]), w_env

    def generalized_force(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(τ_full (n + 6), w_env (6)): what constraintDynamics is given, and the environment's
        wrench on the object at O_e."""
        tau_full = np.empty(self.nv)
        tau_full[: self._ov.start] = self.applied_torque(tau) - self.friction(v[: self._ov.start])
        tau_full[self._ov], w_env = self._environment(q, v)
        return tau_full, w_env

    # ------------------------------------------------------------------------------ dynamics
    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations (n + 6): ``pin.constraintDynamics`` (Baumgarte included; fills
        ``data.lambda_c`` and the constraint datas), or ``pin.aba`` under the grasp springs."""
        tau_full, self._last_w_env = self.generalized_force(q, v, tau)
        if self.compliant:
            self.springs.wrenches(self._aux, q, v)
            return pin.aba(self.model, self.data, q, v, tau_full, self.springs.fext).copy()
        return self.rigid.acceleration(self.model, self.data, q, v, tau_full)

    def stiff_terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """(M, K, D) at (q, v) for ROS2: the mass matrix, the grasp's stiffness and its damping
        with the friction's slope ∂τ_fric/∂θ̇ on the arms' diagonal."""
        M = pin.crba(self.model, self._aux, q)
        M = np.triu(M) + np.triu(M, 1).T
        K, D = self.springs.jacobians(self._aux, q, self.nv)
        D[: self._ov.start, : self._ov.start] += np.diag(self.friction_slope(v[: self._ov.start]))
        return M, K, D

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One integration step of length h with the torque held at tau; returns (q, v).
        ``step_drift`` is then the constraint violation (``last_drift``) at the step's start."""
        if self.integrator == "ros2":
            return self.ros2.step(self, q, v, tau, h)
        if self.integrator == "euler":
            return euler_step(self, q, v, tau, h)
        if h not in self._rk4_substeps:  # the first step of this length (the run's start)
            self._rk4_substeps[h] = rk4_substeps(self, q, v, tau, h)
        n = self._rk4_substeps[h]
        q, v = rk4_step(self, q, v, tau, h / n)
        drift = self.step_drift  # the violation at the step's start, not at a substep's
        for _ in range(n - 1):
            q, v = rk4_step(self, q, v, tau, h / n)
        self.step_drift = drift
        return q, v

    def last_drift(self) -> tuple[float, float]:
        """(position m, rotation rad): the largest constraint violation at the state of the
        last ``acceleration`` call (``RigidGrasp.last_drift``). Compliant grasp: the largest
        grasp deflection (|e_p| m, |e_R| rad) instead."""
        if self.compliant:
            return self.springs.deflection
        return self.rigid.last_drift()

    def drift(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per constraint (r,), the distance (m) and angle (rad) between the two constraint
        frames (Σa as hand i holds it, and the free-flyer's Σa) by forward kinematics: the
        constraint violation, or for the compliant grasp the springs' deflections |e_p|, |e_R|
        (the same two frames)."""
        return self.rigid.drift(self.model, self._aux, q, self.r)

    # ------------------------------------------------------------------------------ sensors
    def measure(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Measurement:
        """Solve the dynamics at (q, v, τ) and read the wrenches from the constraint forces
        (compliant grasp: from the spring–dampers, which do not depend on τ) and the link-side
        joint torques (``joint_torque``) at the solve's accelerations."""
        a = self.acceleration(q, v, tau)
        if self.compliant:
            wrenches = self.springs.wrist_wrenches(self._aux, self._hand_in_joint, self.r)
        else:
            o_a = q[self._oq][:3]
            wrenches = self.rigid.wrist_wrenches(self.data, o_a, self._hand_in_joint, self.r)
        return Measurement.of(
            *wrenches, self._last_w_env.copy(), a, joint_torque=self.joint_torque(v, tau, a)
        )

    # ------------------------------------------------------------------------------ helpers
    def energy(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """(kinetic, potential) energy, J; kinetic includes the rotor inertia (armature),
        potential is the gravity potential of every body (the system's gravity)."""
        kin = float(pin.computeKineticEnergy(self.model, self._aux, q, v))
        pot = float(pin.computePotentialEnergy(self.model, self._aux, q))
        if self.compliant:  # + the grasp springs' ½ k_t |e_p|² + ½ k_r |e_R|²
            k = self.springs.stiffness
            for _, _, _, e_p, e_R in self.springs.wrenches(self._aux, q, np.zeros(self.nv)):
                pot += 0.5 * (k[0] * (e_p @ e_p) + k[3] * (e_R @ e_R))
        return kin, pot

    def hold_torque(self, theta: np.ndarray, wrench_env: np.ndarray | None = None) -> np.ndarray:
        """τ (n,) that holds the chain at rest at θ (consistent, θ̇ = 0): each hand carries 1/r
        of the object's weight (acting at its centre of mass, ``ObjectDescription.com``) and of
        the environment's wrench (W⁺ load sharing, no internal force), τ_i = g_i(θ_i) + J_iᵀ f_hi.
        wrench_env: environment on object at O_e (world)."""
        q, v = self.state(theta, np.zeros(self.n))
        T = self.object_pose(q)
        o_a = T[:3, 3]
        m = self.system.object.mass
        weight = m * np.asarray(self.system.gravity, dtype=float)
        rho = T[:3, :3] @ np.asarray(self.system.object.com, dtype=float)  # O_a -> centre of mass
        f_a = np.concatenate([-weight, -np.cross(rho, weight)])
        if wrench_env is not None:
            cp = np.zeros(3) if self.environment is None else self.environment.contact_point
            o_e = o_a + T[:3, :3] @ np.asarray(cp, dtype=float)
            F = wrench_env[:3]
            f_a = f_a - np.concatenate([F, wrench_env[3:] + np.cross(o_e - o_a, F)])
        f_b = f_a / self.r
        g = pin.computeGeneralizedGravity(self.model, self._aux, q)
        tau = np.zeros(self.n)
        for i in range(self.r):
            sl = self.chain.arm_v[i]
            o_h = self.chain.hand_pose(theta, i)[:3, 3]
            f_h = np.concatenate([f_b[:3], f_b[3:] + np.cross(o_a - o_h, f_b[:3])])
            tau[sl] = g[sl] + self.chain.hand_jacobian(theta, i).T @ f_h
        return tau


def pinocchio_plant(
    system: SystemDescription, environment: Environment | None = None, profile=None, **options
) -> Plant:
    """``Plant`` for a ``profile.PlantProfile`` (grasp, torque limits, integrator); options
    override. ``system`` is the plant's description (``perturbed_system`` already applied)."""
    opts = {} if profile is None else profile.plant_options(system)
    opts.update(options)
    return Plant(system, environment=environment, **opts)


__all__ = [
    "BAUMGARTE_KD",
    "BAUMGARTE_KP",
    "COULOMB_WIDTH",
    "INTEGRATORS",
    "SOLVER_ACCURACY",
    "SOLVER_MAX_ITERATIONS",
    "Environment",
    "ForceSensors",
    "Measurement",
    "Plant",
    "PlantInterface",
    "SensorNoise",
    "pinocchio_plant",
]
