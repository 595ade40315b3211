"""Pinocchio's closed-chain dynamics of r arms rigidly holding one object: the numeric oracle.

Everything here is computed with Pinocchio's own algorithms (``constraintDynamics``, ``crba``,
``nonLinearEffects``, frame Jacobians, forward kinematics); nothing uses the symbolic model of
docs/model.md, which later tests compare with these values.

The model (``ClosedChain``)
    One ``pin.Model`` holds the r arms (arm i through ``reference.add_arm`` with its base pose
    in Σ0 and joint names prefixed ``arm{i}_``; its hand frame is ``arm{i}_hand``) followed by
    the object as a free-flyer joint whose frame is Σa (origin O_a; the body's inertia is
    ``pin.Inertia(mass, com, inertia)``, centre of mass at ``ObjectDescription.com`` in Σa), so
    the full configuration is q = [θ_1; …; θ_r; p_a; quat(R_a)] (n + 7) and the velocity is
    v = [θ̇_1; …; θ̇_r; R_aᵀ v_a; R_aᵀ ω_a] (n + 6, the free-flyer twist is in the BODY frame).
    Arm i's last joint is tied to the object joint by a 6D rigid constraint (CONTACT_6D,
    ReferenceFrame.LOCAL) whose frame on the arm is (hand placement · grasp_i), i.e. Σa as the
    hand holds it, and on the object the identity.

    ``welded=True`` is the same chain without the free-flyer: the object is a body of arm 0's
    last link at Σa as hand 0 holds it, arms 1…r−1 are tied to it by the same constraints, f_e
    enters through the object frame's Jacobian, and hand 0's wrench is what the object's
    Newton–Euler equation leaves. It agrees with the free-flyer to round-off, and stays sound
    for an object far lighter than the arms, whose free-flyer block makes the mass matrix
    ill-conditioned (a 1 g bead: condition near 1e13, the free-flyer's answer off by 1e-3).

Conventions of the results (those of docs/model.md#conventions)
    - s_a = [v_a; ω_a]: linear velocity of O_a and angular velocity, world-aligned; ṡ_a is its
      time derivative (classical accelerations, world axes).
    - Wrenches are [force; moment], world-aligned. f_hi is the wrench of hand i ON the object
      at the hand origin O_hi; arm i obeys D_i θ̈_i + E_i = τ_i − J_iᵀ f_hi, J_i the
      world-aligned geometric Jacobian of the hand at O_hi.
    - f_e is the wrench the object applies to the environment at O_e (moment about O_e); the
      environment applies −f_e at O_e to the object.

Closed-chain consistent states
    A state (θ, θ̇) is consistent when every arm implies the same object pose
    T_a = base_i · FK_i(θ_i) · grasp_i and the same object twist. Three ways to get one:

    (a) ``state_from_object(system, T_a, s_a)``: per-arm inverse kinematics of the hand pose
        T_a · grasp_i⁻¹ (damped Newton in Pinocchio from the arm's home configuration, to 1e-12
        in the log-map error) and θ̇_i = J_i⁺ s_hi, where s_hi = [v_a + ω_a × (O_hi − O_a);
        ω_a] is the hand twist the rigid grasp implies; redundant arms get in addition a random
        null-space velocity of norm ``null_speed``. Raises ``InverseKinematicsError`` if
        the Newton iteration does not converge or ends outside the joint limits.
    (b) ``random_state(system, rng)``: a random object pose near the home object pose (default
        within ±5 cm per axis and a rotation of up to 10°) and a random twist, through (a).
    (c) ``place_bases(system, q_arms)``: no inverse kinematics; a copy of the system whose bases
        are moved so that every hand meets its grasp at the arbitrary configurations q_arms
        (T_a from arm 0, base_i = T_a · grasp_i⁻¹ · FK_i(θ_i)⁻¹), with those as the new home.
        Combined with (a) at the home object pose, it gives states anywhere in joint space.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..description.system import SystemDescription
from .models import ArmReference, add_arm

ArmVector = np.ndarray | Sequence[np.ndarray] | Sequence[float]
"""Joint-space vector of all arms: one (n,) array, or one array per arm (concatenated)."""

IK_TOLERANCE = 1e-12
"""Norm of the log-map error (m and rad) at which the inverse kinematics stops."""
IK_MAX_ITERATIONS = 200
IK_DAMPING_START = 1e-4
IK_DAMPING_MIN = 1e-14
"""Levenberg–Marquardt damping (added to J Jᵀ): starts at IK_DAMPING_START, divided by 10 after
each accepted step down to IK_DAMPING_MIN (negligible, so convergence ends quadratic), times 10
after each rejected one."""
IK_MAX_STEP = 0.5
"""Largest joint step (rad or m, infinity norm) of one Newton iteration."""


class InverseKinematicsError(RuntimeError):
    """The inverse kinematics of an arm failed or ended outside its joint limits."""


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _stack(x: ArmVector, n: int, what: str) -> np.ndarray:
    if isinstance(x, np.ndarray):
        out = np.asarray(x, dtype=float).reshape(-1)
    else:
        out = (
            np.concatenate([np.atleast_1d(np.asarray(p, dtype=float)) for p in x])
            if len(x)
            else np.zeros(0)
        )
    if out.shape != (n,):
        raise ValueError(f"{what}: expected {n} values, got {out.shape[0]}")
    return out


def hand_twist_from_object(s_a: np.ndarray, o_a: np.ndarray, o_h: np.ndarray) -> np.ndarray:
    """Hand twist s_hi = [v_a + ω × (O_hi − O_a); ω] implied by a rigid grasp."""
    v, w = s_a[:3], s_a[3:]
    return np.concatenate([v + np.cross(w, o_h - o_a), w])


def wrench_at(f: np.ndarray, from_point: np.ndarray, to_point: np.ndarray) -> np.ndarray:
    """The wrench [force; moment about from_point] referred to to_point (same force)."""
    return np.concatenate([f[:3], f[3:] + np.cross(from_point - to_point, f[:3])])


@dataclass(frozen=True)
class ClosedChainDynamics:
    """Pinocchio's closed-chain forward dynamics at one state (world-aligned,
    docs/model.md#conventions)."""

    qdd: np.ndarray
    """θ̈ (n,), joint accelerations of all arms, concatenated in arm order."""
    sdot_a: np.ndarray
    """ṡ_a (6,) = [a_a; α_a]: classical linear acceleration of O_a and angular acceleration."""
    hand_wrenches: np.ndarray
    """(r, 6) f_hi, wrench of hand i on the object at O_hi: from arm i's own dynamics
    (J_iᵀ f_hi = τ_i − D_i θ̈_i − E_i, crba + nonLinearEffects + hand Jacobian) when arm i has
    exactly six joints, from the constraint force otherwise (row i = constraint_wrenches[i])."""
    constraint_wrenches: np.ndarray
    """(r, 6) f_hi obtained from Pinocchio's constraint forces data.lambda_c."""
    from_arm_dynamics: tuple[bool, ...]
    """Per arm: whether hand_wrenches[i] came from the arm's own dynamics."""
    T_a: np.ndarray
    """(4, 4) object pose (implied by arm 0)."""
    s_a: np.ndarray
    """(6,) object twist [v_a; ω_a] (implied by arm 0)."""
    hand_origins: np.ndarray
    """(r, 3) O_hi in Σ0."""
    q: np.ndarray
    """Full Pinocchio configuration (n + 7)."""
    v: np.ndarray
    """Full Pinocchio velocity (n + 6), object twist in the body frame."""
    a: np.ndarray
    """Full Pinocchio acceleration (n + 6), object spatial acceleration in the body frame."""
    lambda_c: np.ndarray
    """(6r,) raw data.lambda_c: per constraint the wrench [force; moment] on arm i's last
    joint from the object, at O_a in Σa axes (the constraint frame on the arm side)."""
    iterations: int
    """Proximal iterations used."""

    @property
    def a_a(self) -> np.ndarray:
        """Classical linear acceleration of O_a (3,)."""
        return self.sdot_a[:3]

    @property
    def alpha_a(self) -> np.ndarray:
        """Angular acceleration of the object (3,)."""
        return self.sdot_a[3:]


@dataclass(frozen=True)
class ClosedChainState:
    """A closed-chain consistent state of the arms and the object it implies."""

    q: np.ndarray
    """θ (n,), all arms concatenated."""
    qd: np.ndarray
    """θ̇ (n,)."""
    T_a: np.ndarray
    """(4, 4) object pose the state was built from."""
    s_a: np.ndarray
    """(6,) object twist [v_a; ω_a] it was built from."""


class ClosedChain:
    """One Pinocchio model of all arms plus the free-flying object, with 6D grasp constraints.

    Arms must have at least six joints. ``rotors`` puts each joint's rotor inertia G² J_m into
    ``model.armature`` (Pinocchio's crba and constraintDynamics both include it).
    ``accuracy``/``max_iterations`` go to ``pin.ProximalSettings(accuracy, mu=0, max_iterations)``.

    Attributes:
        system: the description.
        model, data: Pinocchio model (arms first, object free-flyer last) and its data, the
            latter used by ``constraintDynamics``.
        constraint_models, constraint_datas: StdVec lists of the r RigidConstraintModel/Data.
        arm_q, arm_v: per arm, the slice of its joints in q and in v (the same for arms).
        object_q, object_v: slices of the free-flyer in q (7: xyz, quaternion x y z w) and v (6).
        last_joints, hand_frames: per arm, Pinocchio ids of the last joint and the hand frame.
        object_joint: id of the free-flyer joint.
        settings: the ProximalSettings given to ``constraintDynamics``.
    """

    def __init__(
        self,
        system: SystemDescription,
        rotors: bool = True,
        accuracy: float = 1e-14,
        max_iterations: int = 100,
        welded: bool = False,
    ):
        short = [i for i, m in enumerate(system.arms) if m.arm.n < 6]
        if short:
            raise ValueError(
                f"arms {short} have fewer than six joints: a rigid grasp "
                "over-constrains them (singular constraint dynamics)"
            )
        self.system = system
        self.rotors = rotors
        model = pin.Model()
        model.name = system.name
        self.last_joints: list[int] = []
        self.hand_frames: list[int] = []
        self.arm_q: list[slice] = []
        self.arm_v: list[slice] = []
        for i, mount in enumerate(system.arms):
            jid, fid = add_arm(model, mount.arm, mount.base, 0, f"arm{i}_", rotors)
            first = model.joints[jid].idx_v - mount.arm.n + 1
            self.last_joints.append(jid)
            self.hand_frames.append(fid)
            self.arm_v.append(slice(first, first + mount.arm.n))
            self.arm_q.append(
                slice(model.joints[jid].idx_q - mount.arm.n + 1, model.joints[jid].idx_q + 1)
            )
        obj = system.object
        self.welded = welded
        self.body = pin.Inertia(obj.mass, np.asarray(obj.com, dtype=float), np.asarray(obj.inertia))
        held = [
            model.frames[f].placement * pin.SE3(m.grasp)
            for f, m in zip(self.hand_frames, system.arms, strict=True)
        ]
        if welded:  # the object is a body of arm 0's last link, at Σa as hand 0 holds it
            self.object_joint, on_object = self.last_joints[0], held[0]
            self.object_q = self.object_v = slice(self.n, self.n)
        else:
            self.object_joint = model.addJoint(
                0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "object"
            )
            on_object = pin.SE3.Identity()
            jo = model.joints[self.object_joint]
            self.object_q = slice(jo.idx_q, jo.idx_q + 7)
            self.object_v = slice(jo.idx_v, jo.idx_v + 6)
        model.appendBodyToJoint(self.object_joint, self.body, on_object)
        self.object_frame = model.addFrame(
            pin.Frame("object", self.object_joint, on_object, pin.FrameType.OP_FRAME)
        )
        model.gravity.linear = np.asarray(system.gravity, dtype=float)
        self.model = model
        self.data = model.createData()
        self._aux = model.createData()  # for the per-arm dynamics, untouched by the solver
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        self.constrained = list(range(1 if welded else 0, system.r))
        for i in self.constrained:
            self.constraint_models.append(
                pin.RigidConstraintModel(
                    pin.ContactType.CONTACT_6D,
                    model,
                    self.last_joints[i],
                    held[i],
                    self.object_joint,
                    on_object,
                    pin.ReferenceFrame.LOCAL,
                )
            )
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.constraint_models, self.constraint_datas)
        self.settings = pin.ProximalSettings(accuracy, 0.0, max_iterations)

    # ---------------------------------------------------------------------------------------
    @property
    def r(self) -> int:
        return self.system.r

    @property
    def n(self) -> int:
        return self.system.n

    def hand_pose(self, q_arms: ArmVector, i: int) -> np.ndarray:
        """(4, 4) pose of hand i in Σ0 at the arm configuration."""
        q = self._q_with_identity_object(_stack(q_arms, self.n, "q_arms"))
        pin.framesForwardKinematics(self.model, self._aux, q)
        return self._aux.oMf[self.hand_frames[i]].homogeneous.copy()

    def object_pose(self, q_arms: ArmVector, arm: int = 0) -> np.ndarray:
        """T_a = base · FK(θ) · grasp through arm ``arm`` (4, 4)."""
        return self.hand_pose(q_arms, arm) @ self.system.arms[arm].grasp

    def hand_jacobian(self, q_arms: ArmVector, i: int) -> np.ndarray:
        """J_i (6, n_i): world-aligned geometric Jacobian of hand i at O_hi, [v; ω]."""
        q = self._q_with_identity_object(_stack(q_arms, self.n, "q_arms"))
        J = pin.computeFrameJacobian(
            self.model, self._aux, q, self.hand_frames[i], pin.LOCAL_WORLD_ALIGNED
        )
        return J[:, self.arm_v[i]].copy()

    def _q_with_identity_object(self, theta: np.ndarray) -> np.ndarray:
        q = pin.neutral(self.model)
        q[: self.object_q.start] = theta  # arms come first
        return q

    def full_state(
        self, q_arms: ArmVector, qd_arms: ArmVector
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, T_a, s_a): Pinocchio's full configuration and velocity for an arm state.

        The object pose and twist are those implied by arm 0 (for a consistent state every arm
        implies the same): T_a = base_0 · FK_0(θ_0) · grasp_0, ω_a = ω_h0,
        v_a = v_h0 + ω × (O_a − O_h0), and the free-flyer gets [R_aᵀ v_a; R_aᵀ ω_a]."""
        theta = _stack(q_arms, self.n, "q_arms")
        theta_d = _stack(qd_arms, self.n, "qd_arms")
        q = self._q_with_identity_object(theta)
        v = np.zeros(self.model.nv)
        v[: self.object_v.start] = theta_d
        pin.forwardKinematics(self.model, self._aux, q, v)
        pin.updateFramePlacements(self.model, self._aux)
        f0 = self.hand_frames[0]
        hand = self._aux.oMf[f0]
        T_a = hand.homogeneous @ self.system.arms[0].grasp
        s_h = pin.getFrameVelocity(self.model, self._aux, f0, pin.LOCAL_WORLD_ALIGNED).vector
        w = s_h[3:]
        v_a = s_h[:3] + np.cross(w, T_a[:3, 3] - hand.translation)
        s_a = np.concatenate([v_a, w])
        R = T_a[:3, :3]
        if not self.welded:
            q[self.object_q] = pin.SE3ToXYZQUAT(pin.SE3(T_a))
            v[self.object_v] = np.concatenate([R.T @ v_a, R.T @ w])
        return q, v, T_a, s_a

    def environment_generalized_force(self, T_a: np.ndarray, f_e: np.ndarray) -> np.ndarray:
        """Free-flyer generalised force (6,) of −f_e applied at O_e to the object.

        f_e = [force; moment about O_e] the object applies to the environment (world-aligned);
        the result is the body-frame wrench [R_aᵀ F; R_aᵀ M_a] with F = −f_e_force and
        M_a = −f_e_moment + (O_e − O_a) × F, which is the free-flyer's generalised force."""
        f_e = np.asarray(f_e, dtype=float).reshape(6)
        R, o_a = T_a[:3, :3], T_a[:3, 3]
        o_e = o_a + R @ self.system.contact.point
        F = -f_e[:3]
        M = -f_e[3:] + np.cross(o_e - o_a, F)
        return np.concatenate([R.T @ F, R.T @ M])

    def _object_motion(self, q, v, a) -> tuple[pin.Motion, pin.Motion]:
        """The object's body twist and spatial acceleration (Σa axes, at O_a)."""
        if not self.welded:
            return pin.Motion(v[self.object_v]), pin.Motion(a[self.object_v])
        pin.forwardKinematics(self.model, self._aux, q, v, a)
        twist = pin.getFrameVelocity(self.model, self._aux, self.object_frame, pin.LOCAL)
        spatial = pin.getFrameAcceleration(self.model, self._aux, self.object_frame, pin.LOCAL)
        return twist, spatial

    def _constraint_wrenches(self, q, lam, T_a, twist, spatial, body_env):
        """(f_hi from the constraint forces (r, 6) at O_hi, the hand origins (r, 3)).

        lambda_c's block k is the wrench on its arm's last joint at the constraint frame (O_a,
        Σa axes of the grasp as that hand holds it); the hand applies the opposite one to the
        object. Welded, hand 0 has no constraint: its wrench is what the object's Newton-Euler
        equation leaves once the other hands' and the environment's are counted."""
        pin.framesForwardKinematics(self.model, self._aux, q)
        origins = np.array([self._aux.oMf[f].translation for f in self.hand_frames])
        constraint = np.zeros((self.r, 6))
        at_object = np.zeros((self.r, 6))  # the same wrenches about O_a
        for k, i in enumerate(self.constrained):
            frame = self._aux.oMi[self.last_joints[i]] * self.constraint_models[k].joint1_placement
            Rc, oc = frame.rotation, frame.translation
            li = lam[6 * k : 6 * k + 6]
            at_object[i] = -np.concatenate([Rc @ li[:3], Rc @ li[3:]])  # about oc ( = O_a)
            constraint[i] = wrench_at(at_object[i], oc, origins[i])
        if self.welded:
            R = T_a[:3, :3]
            gravity = pin.Motion(np.concatenate([R.T @ self.model.gravity.linear, np.zeros(3)]))
            net = (self.body * (spatial - gravity) + twist.cross(self.body * twist)).vector
            rest = sum(at_object[1:]) + np.concatenate([R @ body_env[:3], R @ body_env[3:]])
            hand0 = np.concatenate([R @ net[:3], R @ net[3:]]) - rest
            constraint[0] = wrench_at(hand0, T_a[:3, 3], origins[0])
        return constraint, origins

    def forward_dynamics(
        self, q_arms: ArmVector, qd_arms: ArmVector, tau: ArmVector, f_e: np.ndarray | None = None
    ) -> ClosedChainDynamics:
        """Closed-chain forward dynamics by ``pin.constraintDynamics``.

        q_arms, qd_arms, tau: θ, θ̇, τ of all arms (n,) or per arm; the state must be closed-chain
        consistent (see the module docstring). f_e: (6,) wrench the object applies to the
        environment at O_e (default zero). Returns θ̈, ṡ_a, f_hi (see ClosedChainDynamics)."""
        q, v, T_a, s_a = self.full_state(q_arms, qd_arms)
        tau_full = np.zeros(self.model.nv)
        tau_full[: self.object_v.start] = _stack(tau, self.n, "tau")
        body_env = np.zeros(6) if f_e is None else self.environment_generalized_force(T_a, f_e)
        if self.welded:  # −f_e through the object frame's Jacobian (body axes, at O_a)
            J_a = pin.computeFrameJacobian(self.model, self._aux, q, self.object_frame, pin.LOCAL)
            tau_full += J_a.T @ body_env
        else:
            tau_full[self.object_v] = body_env
        a = pin.constraintDynamics(
            self.model,
            self.data,
            q,
            v,
            tau_full,
            self.constraint_models,
            self.constraint_datas,
            self.settings,
        ).copy()
        iterations = int(self.settings.iter)
        lam = np.asarray(self.data.lambda_c, dtype=float).copy()

        twist, spatial = self._object_motion(q, v, a)
        R = T_a[:3, :3]  # body-frame spatial acceleration -> classical, world-aligned
        vb, wb, ab, alb = twist.linear, twist.angular, spatial.linear, spatial.angular
        sdot_a = np.concatenate([R @ (ab + np.cross(wb, vb)), R @ alb])
        constraint, origins = self._constraint_wrenches(q, lam, T_a, twist, spatial, body_env)

        # Hand wrenches from each arm's own dynamics: J_iᵀ f_hi = τ_i − D_i θ̈_i − E_i.
        M = pin.crba(self.model, self._aux, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(self.model, self._aux, q, v).copy()
        pin.computeJointJacobians(self.model, self._aux, q)
        pin.updateFramePlacements(self.model, self._aux)
        hand = constraint.copy()
        from_arm = []
        for i, mount in enumerate(self.system.arms):
            sv = self.arm_v[i]
            if mount.arm.n != 6 or (self.welded and i == 0):  # arm 0 carries the object then
                from_arm.append(False)
                continue
            J = pin.getFrameJacobian(
                self.model, self._aux, self.hand_frames[i], pin.LOCAL_WORLD_ALIGNED
            )[:, sv]
            rhs = tau_full[sv] - M[sv, sv] @ a[sv] - nle[sv]
            hand[i] = np.linalg.solve(J.T, rhs)
            from_arm.append(True)
        return ClosedChainDynamics(
            qdd=a[: self.object_v.start].copy(),
            sdot_a=sdot_a,
            hand_wrenches=hand,
            constraint_wrenches=constraint,
            from_arm_dynamics=tuple(from_arm),
            T_a=T_a,
            s_a=s_a,
            hand_origins=origins,
            q=q,
            v=v,
            a=a,
            lambda_c=lam,
            iterations=iterations,
        )


# --------------------------------------------------------------------------------------------
# Consistent states


def _ik_error(ref: ArmReference, target: pin.SE3, q: np.ndarray) -> tuple[np.ndarray, pin.SE3]:
    pin.framesForwardKinematics(ref.model, ref.data, q)
    dM = ref.data.oMf[ref.hand].actInv(target)
    return pin.log6(dM).vector, dM


def _arm_ik(ref: ArmReference, target_in_base: pin.SE3, q0: np.ndarray) -> np.ndarray:
    """Levenberg–Marquardt Newton on e(q) = log6(FK(q)⁻¹ · target) with Pinocchio (LOCAL frame
    Jacobian, Jlog6): a step is kept only if it lowers |e|, the damping adapts, so convergence
    is quadratic near a regular solution."""
    model, fid = ref.model, ref.hand
    q = np.array(q0, dtype=float)
    err, dM = _ik_error(ref, target_in_base, q)
    damping = IK_DAMPING_START
    for _ in range(IK_MAX_ITERATIONS):
        if np.linalg.norm(err) < IK_TOLERANCE:
            return q
        J = pin.computeFrameJacobian(model, ref.data, q, fid, pin.LOCAL)
        # e(q ⊕ dq) ≈ e + Jlog6(dM⁻¹) J dq (Pinocchio's IK example, up to two signs)
        Jl = pin.Jlog6(dM.inverse()) @ J
        dq = Jl.T @ np.linalg.solve(Jl @ Jl.T + damping * np.eye(6), err)
        step = np.max(np.abs(dq))
        if step > IK_MAX_STEP:
            dq *= IK_MAX_STEP / step
        q_new = pin.integrate(model, q, dq)
        err_new, dM_new = _ik_error(ref, target_in_base, q_new)
        if np.linalg.norm(err_new) < np.linalg.norm(err):
            q, err, dM = q_new, err_new, dM_new
            damping = max(damping * 0.1, IK_DAMPING_MIN)
        else:
            damping = min(damping * 10.0, 1e6)
    raise InverseKinematicsError(
        f"arm {ref.arm.name!r}: no convergence in {IK_MAX_ITERATIONS} iterations "
        f"(log-map error {np.linalg.norm(err):.3g})"
    )


def state_from_object(
    system: SystemDescription,
    T_a: np.ndarray,
    s_a: np.ndarray,
    rng: np.random.Generator | None = None,
    null_speed: float = 0.0,
    q_start: ArmVector | None = None,
) -> ClosedChainState:
    """A consistent state (θ, θ̇) in which the object has pose T_a and twist s_a = [v_a; ω_a].

    Per arm: IK of the hand pose T_a · grasp_i⁻¹ from the home configuration (or q_start), then
    θ̇_i = J_i⁺ s_hi (s_hi = [v_a + ω_a × (O_hi − O_a); ω_a]); for a redundant arm a random
    null-space velocity (I − J_i⁺J_i) ξ scaled to norm ``null_speed`` is added. Raises
    InverseKinematicsError when the IK fails or lands outside the joint limits."""
    T_a = np.asarray(T_a, dtype=float)
    s_a = np.asarray(s_a, dtype=float).reshape(6)
    starts = None if q_start is None else system.split(_stack(q_start, system.n, "q_start"))
    if rng is None and null_speed:
        rng = np.random.default_rng()
    qs, qds = [], []
    for i, mount in enumerate(system.arms):
        ref = ArmReference(mount.arm)
        target = pin.SE3(np.linalg.solve(mount.base, T_a @ np.linalg.inv(mount.grasp)))
        q = _arm_ik(ref, target, mount.home if starts is None else starts[i])
        lo, hi = mount.arm.lower, mount.arm.upper
        bad = np.flatnonzero((q < lo) | (q > hi))
        if bad.size:
            raise InverseKinematicsError(
                f"arm {i} ({mount.arm.name}): the IK solution leaves the joint limits at joints "
                f"{bad.tolist()} (q = {np.round(q, 4).tolist()})"
            )
        Rb = mount.base[:3, :3]
        o_h = mount.base[:3, :3] @ ref.fk(q)[:3, 3] + mount.base[:3, 3]
        J = np.kron(np.eye(2), Rb) @ ref.jacobian(q)  # world-aligned
        s_h = hand_twist_from_object(s_a, T_a[:3, 3], o_h)
        J_pinv = np.linalg.pinv(J)
        qd = J_pinv @ s_h
        if mount.arm.n > 6 and null_speed:
            xi = (np.eye(mount.arm.n) - J_pinv @ J) @ rng.standard_normal(mount.arm.n)
            qd = qd + null_speed * xi / np.linalg.norm(xi)
        qs.append(q)
        qds.append(qd)
    return ClosedChainState(
        q=np.concatenate(qs), qd=np.concatenate(qds), T_a=T_a.copy(), s_a=s_a.copy()
    )


def home_object_pose(system: SystemDescription) -> np.ndarray:
    """T_a at the home configuration, through arm 0."""
    m = system.arms[0]
    return m.base @ ArmReference(m.arm).fk(m.home) @ m.grasp


def random_state(
    system: SystemDescription,
    rng: np.random.Generator,
    position: float = 0.05,
    angle: float = np.radians(10.0),
    speed: float = 0.3,
    angular_speed: float = 1.0,
    null_speed: float = 0.0,
) -> ClosedChainState:
    """A random consistent state: object pose = home pose displaced by up to ``position`` (m)
    per axis and rotated by up to ``angle`` (rad) about a random axis (about O_a, world axes);
    twist with components uniform in ±speed (m/s) and ±angular_speed (rad/s); then
    ``state_from_object``."""
    T = home_object_pose(system).copy()
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    T[:3, :3] = pin.exp3(axis * rng.uniform(-angle, angle)) @ T[:3, :3]
    T[:3, 3] += rng.uniform(-position, position, 3)
    s_a = np.concatenate(
        [rng.uniform(-speed, speed, 3), rng.uniform(-angular_speed, angular_speed, 3)]
    )
    return state_from_object(system, T, s_a, rng=rng, null_speed=null_speed)


def place_bases(system: SystemDescription, q_arms: ArmVector) -> SystemDescription:
    """A copy of ``system`` whose bases are moved so that every grasp closes at q_arms.

    Arm 0 keeps its base and fixes T_a = base_0 · FK_0(θ_0) · grasp_0; arm i ≥ 1 gets
    base_i = T_a · grasp_i⁻¹ · FK_i(θ_i)⁻¹. The configurations become the new home."""
    q = system.split(_stack(q_arms, system.n, "q_arms"))
    m0 = system.arms[0]
    T_a = m0.base @ ArmReference(m0.arm).fk(q[0]) @ m0.grasp
    mounts = []
    for i, m in enumerate(system.arms):
        base = (
            m.base
            if i == 0
            else T_a @ np.linalg.inv(m.grasp) @ np.linalg.inv(ArmReference(m.arm).fk(q[i]))
        )
        mounts.append(dataclasses.replace(m, base=base, home=q[i].copy()))
    # The object's home pose moves with arm 0's new home.
    object_pose = None if system.object_pose is None else T_a
    return dataclasses.replace(system, arms=tuple(mounts), object_pose=object_pose)
