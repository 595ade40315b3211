"""The per-arm inverse dynamics (recursive Newton–Euler on symbols, docs/model.md#arm-dynamics)
against Pinocchio's own ``rnea``, and its operation count.

``SymbolicArm.inverse_dynamics(q, qd, qdd)`` is one fused recursion; ``SymbolicArm.rnea`` is its
second half from the stored first half (``joint_trig``, ``bias_state``, what the control step's
measure keeps) plus J_iᵀ R_h f_h for a hand wrench f_h. Pinocchio's ``rnea`` includes the rotor
inertia (``model.armature``); friction, which Pinocchio does not model, is the description's
formula added on its side (``reference.models.friction_torque``), as the E checks do.

Tolerance 1e-10 relative to the torque's magnitude: both sides are double precision with a few
hundred rounding operations on values of order 1..100 (errors near 1e-14), and any wrong term
(a missing rotor inertia, a Coriolis product, a wrong tool offset) is >= 1e-4 of it.
"""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import generator
from generator.model.accuracy import relative_error, worse, worst
from generator.model.symbolic_arm import ArmModelOptions, SymbolicArm, operation_count
from generator.reference import ArmReference
from generator.reference.agreement import random_states
from generator.reference.models import friction_torque

TOL = 1e-10
UR5 = "examples/arms/ur5.toml"
CASES = {
    "puma560 exact friction": ("puma560", ArmModelOptions(friction="exact")),
    "puma560 smooth friction": ("puma560", ArmModelOptions(friction="smooth")),
    "puma560 bare, tilted gravity": (
        "puma560",
        ArmModelOptions(rotors=False, gravity=(1.0, -2.0, -9.0)),
    ),
    "ur5": (UR5, ArmModelOptions()),
    "panda exact friction": ("panda", ArmModelOptions(friction="exact")),
}


def _reference(ref: ArmReference, options: ArmModelOptions, q, qd, qdd) -> np.ndarray:
    tau = pin.rnea(ref.model, ref.data, q, qd, qdd).copy()
    if options.friction != "none":
        width = options.smooth_width if options.friction == "smooth" else None
        tau += friction_torque(ref.arm, qd, width)
    return tau


@pytest.mark.parametrize("case", list(CASES))
def test_inverse_dynamics_matches_pinocchio_rnea(case):
    name, options = CASES[case]
    arm = generator.load_arm(name)
    model = SymbolicArm(arm, options)
    ref = ArmReference(arm, options.gravity, options.rotors)
    ex = model.expressions
    first_half = ca.Function("half", [model.q, model.qd], [ex["trig"], ex["bias_state"]])
    fric = ca.Function("fric", [model.q, model.qd], [ex["friction"]])
    rng = np.random.default_rng(7)
    errors = {"fused": 0.0, "split": 0.0}
    for q, qd in random_states(arm, 100, rng):
        qdd = rng.uniform(-5.0, 5.0, arm.n)
        f_h = rng.normal(scale=20.0, size=6)
        want = _reference(ref, options, q, qd, qdd)
        got = np.array(model.inverse_dynamics(q, qd, qdd)).ravel()
        errors["fused"] = worse(errors["fused"], relative_error(got, want))
        # the split form, with a hand wrench: + J_iᵀ [R_h f; R_h m] (Pinocchio's frame Jacobian)
        r_h = ref.fk(q)[:3, :3]
        want = want + ref.jacobian(q).T @ np.concatenate([r_h @ f_h[:3], r_h @ f_h[3:]])
        trig, state = first_half(q, qd)
        got = np.array(model.rnea(trig, state, qdd, f_h) + fric(q, qd)).ravel()
        errors["split"] = worse(errors["split"], relative_error(got, want))
    assert worst(errors.values()) <= TOL, errors


OPS = {"puma560": 478, UR5: 470, "panda": 824}
"""Arithmetic operations of the fused inverse dynamics (rotors on, no friction), as measured
(for scale, the PUMA's D + E is 840, its recursive Newton–Euler by the book about 1560 and
Armstrong, Khatib & Burdick's explicit model 1165)."""


@pytest.mark.parametrize("name", list(OPS))
def test_operation_counts(name):
    """The PUMA 560 target (issue 15): an exact inverse dynamics in at most 600 operations, both
    fused and split as the step runs it (first half in measure, second in control); no arm
    grows past the count measured when this was written."""
    model = SymbolicArm(generator.load_arm(name), ArmModelOptions(friction="none"))
    ex = model.expressions
    half = ca.Function("h", [model.q, model.qd], [ex["trig"], ex["bias_state"]], {"cse": True})
    fused, split = (
        operation_count(model.inverse_dynamics),
        (operation_count(half) + operation_count(model.rnea)),
    )
    assert fused <= OPS[name]
    assert fused < operation_count(model.dynamics)
    if name == "puma560":
        assert fused <= 600 and split <= 600, (fused, split)
