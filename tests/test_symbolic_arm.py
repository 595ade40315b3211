"""The CasADi per-arm model against Pinocchio's own algorithms (crba, nonLinearEffects, frame
Jacobian, frame classical acceleration, forward kinematics).

Tolerance 1e-10 relative to each quantity's magnitude: both sides are double precision with
~1e3 rounding operations on values of order 1..100, giving errors near 1e-14..1e-13; 1e-10
leaves that margin yet is orders of magnitude below any wrong term (a missing rotor inertia or
Coriolis product is >= 1e-4 of the magnitude).
"""

import numpy as np
import pytest

import generator
from generator.model.accuracy import worse, worst
from generator.model.symbolic_arm import ArmModelOptions, SymbolicArm, operation_count
from generator.reference import ArmReference
from generator.reference.agreement import QUANTITIES, evaluate, named_states, random_states

TOL = 1e-10
SAMPLES = 200

CASES = {
    "puma560 rotors+exact friction": ("puma560", ArmModelOptions(rotors=True, friction="exact")),
    "puma560 rotors+smooth friction": ("puma560", ArmModelOptions(rotors=True, friction="smooth")),
    "puma560 bare": ("puma560", ArmModelOptions(rotors=False, friction="none")),
    "puma560 tilted gravity": ("puma560", ArmModelOptions(gravity=(1.0, -2.0, -9.0))),
    "panda": ("panda", ArmModelOptions()),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    name, options = CASES[request.param]
    arm = generator.load_arm(name)
    return arm, SymbolicArm(arm, options), ArmReference(arm, options.gravity, options.rotors)


def test_random_states_match_pinocchio(case):
    arm, model, ref = case
    rng = np.random.default_rng(1)
    errors = dict.fromkeys(QUANTITIES, 0.0)
    for q, qd in random_states(arm, SAMPLES, rng):
        for k, e in evaluate(model, ref, q, qd).items():
            errors[k] = worse(errors[k], e)
    assert worst(errors.values()) <= TOL, errors


def test_named_configurations_match_pinocchio(case):
    arm, model, ref = case
    states = named_states(arm, np.random.default_rng(2))
    assert states, "every preset ships named configurations"
    for name, q, qd in states:
        errors = evaluate(model, ref, q, qd)
        assert worst(errors.values()) <= TOL, (name, errors)


def test_individual_functions_equal_the_bundle():
    arm = generator.load_arm("puma560")
    model = SymbolicArm(arm, ArmModelOptions(friction="exact"))
    q, qd = np.linspace(-1, 1, 6), np.linspace(0.5, -0.7, 6)
    t, j, jd, d, e = (np.array(x) for x in model.bundle(q, qd))
    # Same expressions, so identical bits are expected, not merely close.
    assert np.array_equal(np.array(model.fk(q)), t)
    assert np.array_equal(np.array(model.jacobian(q)), j)
    assert np.array_equal(np.array(model.Jdot_qdot(q, qd)), jd)
    assert np.array_equal(np.array(model.mass_matrix(q)), d)
    assert np.array_equal(np.array(model.bias(q, qd)), e)


def test_mass_matrix_symmetric_positive_definite():
    arm = generator.load_arm("puma560")
    model = SymbolicArm(arm)
    for q, _ in random_states(arm, 20, np.random.default_rng(3)):
        d = np.array(model.mass_matrix(q))
        assert np.array_equal(d, d.T)
        assert np.linalg.eigvalsh(d).min() > 0


def test_rotor_inertia_is_on_the_diagonal_only():
    arm = generator.load_arm("puma560")
    with_r = SymbolicArm(arm, ArmModelOptions(rotors=True))
    without = SymbolicArm(arm, ArmModelOptions(rotors=False))
    q = np.array([0.3, -0.2, 0.5, 0.1, 0.4, -0.6])
    diff = np.array(with_r.mass_matrix(q)) - np.array(without.mass_matrix(q))
    np.testing.assert_allclose(diff, np.diag([j.armature for j in arm.joints]), rtol=0, atol=1e-15)


def test_puma560_operation_count_within_explicit_model():
    """D + E of the PUMA 560 without friction: at most the 1165 operations of the explicit model
    of Armstrong, Khatib & Burdick (1986)."""
    model = SymbolicArm(generator.load_arm("puma560"), ArmModelOptions(friction="none"))
    assert operation_count(model.dynamics) <= 1165
    assert model.dynamics.n_instructions() <= 1165


def test_options_are_validated():
    with pytest.raises(ValueError, match="friction"):
        ArmModelOptions(friction="sticky")
    with pytest.raises(ValueError, match="smooth_width"):
        ArmModelOptions(smooth_width=0.0)
