"""The rigid grasp of the Pinocchio plant: 6D constraints, their forces and their drift.

Constraints
    6D rigid, solved by ``pin.constraintDynamics`` (proximal settings with μ = 0: an exact
    KKT solve). Baumgarte stabilisation
    (``RigidConstraintModel.setBaumgarteCorrectorParameters``): the constraint acceleration is
    driven to −K_p e − K_d ė (e the 6D placement error of the two constraint frames, LOCAL),
    so drift obeys ë + K_d ė + K_p e = 0 (its source, the integrator's truncation error,
    aside). Defaults (``pinocchio_plant``) K_p = ``BAUMGARTE_KP`` = 1e4 s⁻², K_d =
    ``BAUMGARTE_KD`` = 200 s⁻¹: ω = 100 rad/s, critically damped, so a drift decays in
    ~50 ms while ω·dt = 0.1 at 1 ms keeps the discretised correction loop well inside the
    stability limits of both integrators.

Wrist sensors (rigid grasp)
    Pinocchio's ``data.lambda_c`` holds, per constraint, the wrench [force; moment] the object
    applies to arm i's last joint, at the constraint frame's origin (O_a as hand i holds it) in
    that frame's axes. The hand's wrench on the object is its opposite; it is referred to the
    hand origin O_hi and expressed in hand-frame axes: f_h,i = [R_hiᵀ F; R_hiᵀ (M + (c − O_hi) ×
    F)], c the constraint frame origin. That is what the C runtime reads.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .interface import Measurement, cross3

SOLVER_ACCURACY = 1e-12
SOLVER_MAX_ITERATIONS = 10


class RigidGrasp:
    """The r CONTACT_6D constraints of a ``ClosedChain``'s grasps on a plant's ``pin.Model``,
    with their own constraint datas, Baumgarte correction and proximal settings (μ = 0: an
    exact KKT solve)."""

    def __init__(self, chain, model: pin.Model, data: pin.Data, baumgarte: tuple[float, float]):
        self.chain = chain
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        corrector = pin.BaumgarteCorrectorParameters(*baumgarte)
        for cm in chain.constraint_models:
            c = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_6D,
                model,
                cm.joint1_id,
                cm.joint1_placement,
                cm.joint2_id,
                cm.joint2_placement,
                pin.ReferenceFrame.LOCAL,
            )
            c.setBaumgarteCorrectorParameters(corrector)
            self.constraint_models.append(c)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(model, data, self.constraint_models, self.constraint_datas)
        self.settings = pin.ProximalSettings(SOLVER_ACCURACY, 0.0, SOLVER_MAX_ITERATIONS)

    def acceleration(
        self, model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, tau_full: np.ndarray
    ) -> np.ndarray:
        """Joint accelerations (nv,) by ``pin.constraintDynamics``; fills ``data.lambda_c`` and
        the constraint datas for this state."""
        return pin.constraintDynamics(
            model,
            data,
            q,
            v,
            tau_full,
            self.constraint_models,
            self.constraint_datas,
            self.settings,
        ).copy()

    def wrist_wrenches(
        self, data: pin.Data, o_a: np.ndarray, hand_in_joint: list, r: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f_h (6r,), f_h world (r, 6), f_b (r, 6)) from the constraint forces of the last
        ``acceleration`` (module docstring); o_a the object's origin (world)."""
        lam = np.asarray(data.lambda_c, dtype=float)
        f_h, f_hw, f_b = np.zeros(6 * r), np.zeros((r, 6)), np.zeros((r, 6))
        for i, cd in enumerate(self.constraint_datas):
            c1 = cd.oMc1  # constraint frame on arm i (O_a as hand i holds it), world
            Rc, oc = c1.rotation, c1.translation
            li = lam[6 * i : 6 * i + 6]
            F = -(Rc @ li[:3])
            M_c = -(Rc @ li[3:])  # about oc
            hand = data.oMi[self.chain.last_joints[i]] * hand_in_joint[i]
            Rh, oh = hand.rotation, hand.translation
            M_h = M_c + cross3(oc - oh, F)
            f_hw[i] = np.concatenate([F, M_h])
            f_h[6 * i : 6 * i + 6] = np.concatenate([Rh.T @ F, Rh.T @ M_h])
            f_b[i] = np.concatenate([F, M_c + cross3(oc - o_a, F)])
        return f_h, f_hw, f_b

    def last_drift(self) -> tuple[float, float]:
        """(position m, rotation rad): the largest constraint violation at the state of the
        last ``acceleration`` call (from the constraint datas' c1Mc2; the rotation as the sine
        of the angle, exact to O(angle³) for the small violations it is meant for)."""
        pos, rot = 0.0, 0.0
        for cd in self.constraint_datas:
            M = cd.c1Mc2
            p, R = M.translation, M.rotation
            pos = max(pos, math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]))
            # sin of the angle, from the skew part of R (the angle itself to O(angle³))
            a, b, c = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
            rot = max(rot, 0.5 * math.sqrt(a * a + b * b + c * c))
        return pos, rot

    def drift(
        self, model: pin.Model, aux: pin.Data, q: np.ndarray, r: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per constraint (r,), the distance (m) between the origins of the two constraint
        frames (Σa as hand i holds it, and the free-flyer's Σa) and the angle (rad) between
        them, computed by forward kinematics alone."""
        pin.forwardKinematics(model, aux, q)
        pos, rot = np.zeros(r), np.zeros(r)
        for i, cm in enumerate(self.constraint_models):
            c1 = aux.oMi[cm.joint1_id] * cm.joint1_placement
            c2 = aux.oMi[cm.joint2_id] * cm.joint2_placement
            pos[i] = np.linalg.norm(c1.translation - c2.translation)
            rot[i] = np.linalg.norm(pin.log3(c1.rotation.T @ c2.rotation))
        return pos, rot


__all__ = ["SOLVER_ACCURACY", "SOLVER_MAX_ITERATIONS", "Measurement", "RigidGrasp"]
