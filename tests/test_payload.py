"""The object's payload as a run-time input, and its identification in the C runtime.

* ``SymbolicSystem``: every payload Function called without ``payload`` equals the call with
  ``payload_default`` (the description's object); a payload that differs changes exactly the
  Functions that should depend on it.
* The runtime's payload check (``ctrl_payload_valid``) agrees with the description loader's
  inertia check on a few cases.
* Identification through the binding (``Controller.identify_payload``) from the wrist wrenches of
  the Pinocchio plant holding the rod at rest in three poses, the plant's rod 20 % heavier than
  the description and its centre of mass offset by (3, −2, 1) cm: exact data recovers m and c
  to IDEAL_TOL; with the realistic profile's sensor noise (σ 0.5 N, 0.05 N m per component,
  30 samples per pose) to NOISY_MASS_TOL and NOISY_COM_TOL. The controller's payload is then the
  estimate, and its gravity hold matches the plant's.
"""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from generator.description.spatial import rpy_matrix
from generator.description.system import ObjectDescription, load_system
from generator.model.accuracy import worse
from generator.model.symbolic_system import SymbolicSystem
from generator.reference.check import alternate_payload
from generator.reference.closed_chain import home_object_pose, state_from_object

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

SYSTEM = load_system("dual_puma560_rod")
TRUE_COM = np.array([0.03, -0.02, 0.01])
IDEAL_TOL = 1e-6
"""kg and m: the ideal plant's wrenches come from a constraint solve at 1e-14; the hold torque
leaves the object at rest (accelerations ~6e-9), so the recovery is exact to ~5e-11 (observed)."""
NOISY_MASS_TOL = 0.02
"""kg: force noise 0.5 N per component on two hands over 90 samples gives a mass error of
σ √2 / (|g| √90) ~ 0.008 kg (1 σ); observed over 10 seeds: mean 0.006, worst 0.013 kg."""
NOISY_COM_TOL = 0.02
"""m: the moment rows see the force noise through the 0.55 m sticks (~0.4 N m), so c is
determined to ~5 mm by three poses 25° apart (observed over 10 seeds, largest component: mean
4.6 mm, worst 6.8 mm)."""


def _poses(system, angles=((0, 0, 0), (25, 0, 0), (0, -25, 10))):
    """Consistent rest states with the object turned from home by rpy (degrees, world axes)."""
    home = home_object_pose(system)
    out = []
    for rpy in angles:
        T = home.copy()
        T[:3, :3] = rpy_matrix(*np.radians(rpy)) @ home[:3, :3]
        out.append(state_from_object(system, T, np.zeros(6)).q)
    return out


def test_payload_default_and_dependence():
    model = SymbolicSystem(SYSTEM)
    np.testing.assert_array_equal(model.payload_default, SYSTEM.object.payload())
    assert model.payload_default[0] == SYSTEM.object.mass
    rng = np.random.default_rng(3)
    th, dth = SYSTEM.home + rng.uniform(-0.2, 0.2, SYSTEM.n), rng.normal(size=SYSTEM.n)
    sig, f_h, acc = np.zeros(SYSTEM.n), rng.normal(size=12), rng.normal(size=6)
    other = alternate_payload(SYSTEM)
    args = {
        "M_a": (th,),
        "N_a": (th, dth),
        "H": (th,),
        "L": (th, dth, sig),
        "L_dls": (th, dth, sig, 0.05),
        "sensor": (th, dth, f_h, acc),
        "measure": (th, dth, f_h, acc),
    }
    for name, a in args.items():
        f = getattr(model, name)
        assert f.name_in()[-1] == "payload"
        without = f(*a)
        with_default = f(*a, model.payload_default)
        changed = f(*a, other)
        without, with_default, changed = (
            [np.array(x) for x in (v if isinstance(v, tuple) else (v,))]
            for v in (without, with_default, changed)
        )
        for x, y in zip(without, with_default, strict=True):
            np.testing.assert_array_equal(x, y)
        assert any(np.abs(x - y).max() > 1e-6 for x, y in zip(without, changed, strict=True)), name
    # the step terms do not depend on the payload; control does
    terms = np.array(model.measure(th, dth, f_h, acc)[5]).ravel()
    np.testing.assert_array_equal(
        terms, np.array(model.measure(th, dth, f_h, acc, other)[5]).ravel()
    )
    x_p, x_f = rng.normal(size=12), rng.normal(size=12)
    t0 = np.array(model.control(terms, sig, x_p, x_f)[0])  # tau_pm: M_a and N_a enter it
    t1 = np.array(model.control(terms, sig, x_p, x_f, other)[0])
    assert np.abs(t0 - t1).max() > 1e-3
    # the Functions without the object's inertia have no payload input
    for name in ("z", "u", "J", "Jdot_qdot", "Jpinv", "D_h", "D_e", "J_e", "Psi", "arm_terms"):
        assert "payload" not in getattr(model, name).name_in(), name


def test_object_round_trips_through_the_payload_vector():
    obj = ObjectDescription.from_payload(alternate_payload(SYSTEM))
    np.testing.assert_allclose(
        ObjectDescription.from_payload(obj.payload()).inertia, obj.inertia, rtol=0, atol=0
    )
    np.testing.assert_array_equal(obj.payload(), alternate_payload(SYSTEM))


@pytest.fixture(scope="module")
def ctrl():
    from generator.codegen.runtime_binding import Controller

    return Controller()


@needs_gcc
def test_runtime_payload_check(ctrl):
    from generator.codegen.runtime_binding import ERR_PAYLOAD, OK

    np.testing.assert_array_equal(ctrl.payload, SYSTEM.object.payload())
    assert ctrl.validate() == OK
    assert ctrl.payload_valid(alternate_payload(SYSTEM))
    bad = {
        "mass 0": (0, 0.0),
        "com 11 m": (1, 11.0),
        "I_xx negative": (4, -1e-3),
        "triangle": (6, 1.0),
    }
    for what, (k, value) in bad.items():
        p = SYSTEM.object.payload()
        p[k] = value
        assert not ctrl.payload_valid(p), what
        saved = ctrl.payload.copy()
        ctrl.payload = p
        assert ctrl.validate() == ERR_PAYLOAD, what
        ctrl.payload = saved
    assert ctrl.validate() == OK


def _plant_samples(plant_system, poses, noise=None, repeats=1, seed=0):
    """(theta, f_h) at rest from the rigid Pinocchio plant under its exact hold torque."""
    from generator.simulation.plant.pinocchio_plant import Plant

    plant = Plant(plant_system)
    rng = np.random.default_rng(seed)
    samples, worst_acc = [], 0.0
    for q_arms in poses:
        q, v = plant.state(q_arms, np.zeros(plant_system.n))
        meas = plant.measure(q, v, plant.hold_torque(q_arms))
        worst_acc = worse(worst_acc, float(np.abs(meas.acceleration).max()))
        for _ in range(repeats):
            f_h = meas.f_h.copy()
            if noise is not None:
                f_h += np.tile(
                    np.r_[np.full(3, noise[0]), np.full(3, noise[1])], 2
                ) * rng.standard_normal(f_h.size)
            samples.append((q_arms, f_h))
    return samples, worst_acc


@needs_gcc
@pytest.mark.parametrize("noisy", [False, True], ids=["ideal", "noisy"])
def test_identification_recovers_a_heavier_offset_rod(ctrl, noisy):
    from generator.codegen.runtime_binding import OK

    heavy = dataclasses.replace(
        SYSTEM.object,
        mass=SYSTEM.object.mass * 1.2,
        inertia=np.asarray(SYSTEM.object.inertia) * 1.2,
        com=TRUE_COM,
    )
    plant_system = dataclasses.replace(SYSTEM, object=heavy)
    poses = _poses(SYSTEM)
    samples, acc = _plant_samples(
        plant_system,
        poses,
        noise=(0.5, 0.05) if noisy else None,
        repeats=30 if noisy else 1,
        seed=5,
    )
    assert acc < 1e-6, f"the hold torque does not hold the plant at rest ({acc:g})"
    ctrl.init()
    est = ctrl.identify_payload(samples)
    assert est["rc"] == OK, est
    assert est["rank"] == 4 and est["samples"] == len(samples)
    assert est["condition"] < 100.0, est["condition"]
    mass_tol, com_tol = (NOISY_MASS_TOL, NOISY_COM_TOL) if noisy else (IDEAL_TOL, IDEAL_TOL)
    assert abs(est["mass"] - heavy.mass) < mass_tol, est
    np.testing.assert_allclose(est["com"], TRUE_COM, rtol=0, atol=com_tol)
    # written into the controller's payload: m, c, and the inertia scaled by the mass ratio
    p = ctrl.payload
    assert p[0] == pytest.approx(est["mass"], rel=1e-12)
    np.testing.assert_allclose(p[1:4], est["com"], rtol=1e-12)
    np.testing.assert_allclose(
        p[4:], SYSTEM.object.payload()[4:] * est["mass"] / SYSTEM.object.mass, rtol=1e-12
    )
    assert ctrl.validate() == OK
    if not noisy:
        # the runtime's gravity hold with the identified payload is the plant's hold torque
        model = SymbolicSystem(SYSTEM)
        for q_arms in poses:
            tau_hold = np.asarray(model.L(q_arms, np.zeros(SYSTEM.n), np.zeros(SYSTEM.n), p))
            tau_plant = _plant_hold(plant_system, q_arms)
            assert np.abs(tau_hold.ravel() - tau_plant).max() < 1e-5


def _plant_hold(plant_system, q_arms):
    """The plant's hold torque, rotors and friction aside (they vanish at rest)."""
    from generator.simulation.plant.pinocchio_plant import Plant

    return Plant(plant_system).hold_torque(q_arms)


@needs_gcc
def test_identification_refuses_a_single_pose(ctrl):
    from generator.codegen.runtime_binding import ERR_IDENT

    samples, _ = _plant_samples(SYSTEM, _poses(SYSTEM, angles=((0, 0, 0),)), repeats=3)
    ctrl.init()
    before = ctrl.payload.copy()
    est = ctrl.identify_payload(samples)
    assert est["rc"] == ERR_IDENT and est["rank"] == 3
    assert est["mass"] == pytest.approx(SYSTEM.object.mass, abs=1e-6)  # the mass alone is fine
    np.testing.assert_array_equal(ctrl.payload, before)
