"""The compliant grasp of the Pinocchio plant: a spring–damper between each hand and the object.

Compliant grasp (``grasp``: a ``profile.GraspCompliance``; None = the rigid constraints)
    No constraint: the same model (arms and free-flyer object) under ``pin.aba`` with the grasp
    springs as external forces. For arm i, G_i = T_hand_i · grasp_i (where Σa would be if the
    grasp were rigid; the frame ``chain.constraint_models[i].joint1_placement`` on arm i's last
    joint), A = the object frame Σa. e_p = p_G − p_A, e_R = log(R_G R_Aᵀ) (world rotation
    vector), e_v = v_G − v_A (velocities of the frame origins), e_ω = ω_G − ω_A, world axes.
    The object receives F_i = k_t e_p + c_t e_v at O_a and M_i = k_r e_R + c_r e_ω; the hand
    receives −F_i at the point p_A and −M_i (momentum conserved). Pinocchio's fext are in the
    LOCAL joint frame at the joint origin: on arm i's last joint (R_j, p_j)
    [R_jᵀ(−F_i); R_jᵀ(−M_i + (p_A − p_j) × (−F_i))], on the free-flyer (whose joint frame is Σa)
    [R_aᵀ F_i; R_aᵀ M_i]. Damping c_t = 2ζ√(k_t m_a), c_r = 2ζ√(k_r trace(I_a)/3) of the
    plant's object unless given. ``state`` puts the object at the springs' static sag under its
    weight, p_A = p_G + m_a g/(r k_t) (exact at rest without environment), so a run at rest
    starts at equilibrium. ``drift`` / ``last_drift`` report the grasp deflection (|e_p|,
    |e_R|) instead of a constraint violation.

    Stiffness. With the defaults the grasp's fastest modes are far above the control rate: the
    translational ones at √(k_t/m) ≈ 1000-1500 rad/s (ζ = 0.1), and the rod's rotation about
    its own axis, I_xx = 9e-5 kg m² against two hands (the wrist rotors, ~0.2 kg m², barely
    move), is overdamped with a fast real eigenvalue ≈ −2 c_r / I_xx ≈ −1.7e5 s⁻¹ (c_r = 7.6
    N m s/rad from trace(I_a)/3 = 0.144 kg m²). Explicit RK4 would need h < 2.78/1.7e5 =
    16 µs. Hence the default integrator of the compliant plant is "ros2".
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .interface import cross3


class GraspSprings:
    """The r grasp spring–dampers of a ``ClosedChain`` (module docstring) on a plant's private
    ``pin.Model`` copy, to which ``__init__`` adds the grasp frames G_i (before the plant
    creates its datas). Every method takes the plant's auxiliary ``pin.Data``."""

    def __init__(self, chain, model: pin.Model, grasp, obj):
        self.chain, self.model, self.grasp = chain, model, grasp
        self.frames = [
            model.addFrame(
                pin.Frame(
                    f"arm{i}_grasp", cm.joint1_id, cm.joint1_placement, pin.FrameType.OP_FRAME
                )
            )
            for i, cm in enumerate(chain.constraint_models)
        ]
        self.object_frame = model.getFrameId("object")
        c_t, c_r = grasp.damping(obj)
        self.stiffness = np.r_[np.full(3, float(grasp.k_t)), np.full(3, float(grasp.k_r))]
        self.damping = np.r_[np.full(3, c_t), np.full(3, c_r)]
        # G_i on arm i's last joint: hand placement · grasp_i
        self.grasp_in_joint = [cm.joint1_placement for cm in chain.constraint_models]
        self.fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            self.fext.append(pin.Force.Zero())
        self.last: list | None = None
        """Per arm (F_i, M_i, p_A, e_p, e_R) of the last ``wrenches`` call."""
        self.deflection = (0.0, 0.0)
        """(|e_p| m, |e_R| rad), the largest over the arms, of the last ``wrenches`` call."""

    def wrenches(self, aux: pin.Data, q: np.ndarray, v: np.ndarray) -> list[tuple]:
        """Per arm (F_i, M_i, p_A, e_p, e_R) at (q, v): the spring–damper's force and moment on
        the object (world, F at O_a), O_a and the deflections (module docstring). Also fills
        ``fext`` for ``pin.aba``."""
        model = self.model
        pin.forwardKinematics(model, aux, q, v)
        pin.updateFramePlacements(model, aux)
        lwa = pin.LOCAL_WORLD_ALIGNED
        oMa = aux.oMf[self.object_frame]
        R_A, p_A = oMa.rotation, oMa.translation
        s_A = pin.getFrameVelocity(model, aux, self.object_frame, lwa).vector
        k, c = self.stiffness, self.damping
        out = []
        W_obj = np.zeros(6)  # the springs' wrench on the object, at the world origin
        pos = rot = 0.0
        for i, jid in enumerate(self.chain.last_joints):
            fid = self.frames[i]
            G = aux.oMf[fid]
            e_p = G.translation - p_A
            e_R = pin.log3(G.rotation @ R_A.T)
            e_s = pin.getFrameVelocity(model, aux, fid, lwa).vector - s_A
            F = k[0] * e_p + c[0] * e_s[:3]
            M = k[3] * e_R + c[3] * e_s[3:]
            out.append((F, M, p_A, e_p, e_R))
            w = np.concatenate([F, M + cross3(p_A, F)])  # at the world origin
            W_obj += w
            self.fext[jid] = aux.oMi[jid].actInv(pin.Force(-w))  # the hand: the opposite
            pos = max(pos, math.sqrt(e_p @ e_p))
            rot = max(rot, math.sqrt(e_R @ e_R))
        self.fext[self.chain.object_joint] = aux.oMi[self.chain.object_joint].actInv(
            pin.Force(W_obj)
        )
        self.last = out
        self.deflection = (pos, rot)
        return out

    def jacobians(self, aux: pin.Data, q: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """(K, D) (nv, nv): the grasp's stiffness Σ J_relᵀ diag(k) J_rel and damping
        Σ J_relᵀ diag(c) J_rel, J_rel = J_G − J_A (world-aligned, at the frames' origins)."""
        model = self.model
        pin.computeJointJacobians(model, aux, q)
        J_A = pin.getJointJacobian(model, aux, self.chain.object_joint, pin.LOCAL_WORLD_ALIGNED)
        K = np.zeros((nv, nv))
        D = np.zeros((nv, nv))
        for i, jid in enumerate(self.chain.last_joints):
            oMj = aux.oMi[jid]
            J = pin.getJointJacobian(model, aux, jid, pin.LOCAL_WORLD_ALIGNED).copy()
            d = (oMj * self.grasp_in_joint[i]).translation - oMj.translation
            J[:3] -= np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]]) @ J[3:]
            Jr = J - J_A
            K += Jr.T @ (self.stiffness[:, None] * Jr)
            D += Jr.T @ (self.damping[:, None] * Jr)
        return K, D

    def wrist_wrenches(
        self, aux: pin.Data, hand_in_joint: list, r: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f_h (6r,), f_h world (r, 6), f_b (r, 6)) of the last ``wrenches`` call (its
        kinematics in ``aux``): f_h,i = [R_hiᵀ F_i; R_hiᵀ (M_i + (p_A − p_hi) × F_i)]."""
        f_h, f_hw, f_b = np.zeros(6 * r), np.zeros((r, 6)), np.zeros((r, 6))
        for i, (F, M, p_A, _, _) in enumerate(self.last):
            hand = aux.oMi[self.chain.last_joints[i]] * hand_in_joint[i]
            Rh, oh = hand.rotation, hand.translation
            M_h = M + cross3(p_A - oh, F)
            f_hw[i] = np.concatenate([F, M_h])
            f_h[6 * i : 6 * i + 6] = np.concatenate([Rh.T @ F, Rh.T @ M_h])
            f_b[i] = np.concatenate([F, M])
        return f_h, f_hw, f_b

    def static_sag(self, obj, gravity: np.ndarray, r: int) -> np.ndarray:
        """(3,) the object's offset under its weight, m_a g / (r k_t) (exact at rest without an
        environment)."""
        return obj.mass * np.asarray(gravity, float) / (r * self.stiffness[0])
