"""The loop model (generator.simulation.control.loop_model, cell_model): its plant against the
simulator's own linearisation, its law against the earlier loops where they overlap, its
observer against what an observer must do."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from generator.description.system import load_system
from generator.simulation.control import cell_model as cm
from generator.simulation.control import force_loop as fl
from generator.simulation.control import loop_model as lm
from generator.simulation.control.gains import GAINS
from generator.simulation.plant.pinocchio_plant import Plant
from generator.simulation.plant.profile import PlantProfile


def _simulator_linearisation(system, grasp) -> np.ndarray:
    """Eigenvalues of the Pinocchio plant's continuous dynamics at home, at rest, gravity off
    and τ = 0 (an equilibrium with the springs relaxed), by finite differences of its own
    ``acceleration`` (ABA under the grasp springs and its friction law): q perturbed in the
    tangent space (pin.integrate, the free-flyer's body-frame twist, as v), central
    differences; v forward (+ε, the friction law's θ̇ > 0 branch: Tc+)."""
    plant = Plant(system, gravity=False, grasp=grasp)
    theta = np.concatenate([m.home for m in system.arms])
    q, v = plant.state(theta, np.zeros(system.n))
    tau = np.zeros(system.n)
    nv, eps = plant.nv, 1e-7
    a0 = plant.acceleration(q, v, tau)
    Aq, Av = np.zeros((nv, nv)), np.zeros((nv, nv))
    for i in range(nv):
        dq = np.zeros(nv)
        dq[i] = eps
        up = plant.acceleration(pin.integrate(plant.model, q, dq), v, tau)
        down = plant.acceleration(pin.integrate(plant.model, q, -dq), v, tau)
        Aq[:, i] = (up - down) / (2 * eps)
        dv = v.copy()
        dv[i] += eps
        Av[:, i] = (plant.acceleration(q, dv, tau) - a0) / eps
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [Aq, Av]])
    return np.linalg.eigvals(A)


def _sorted(e):
    return e[np.lexsort((np.round(e.imag, 6), np.round(e.real, 6)))]


@pytest.mark.parametrize("name", ["dual_puma560_rod", "triple_puma560_plate"])
def test_cell_plant_has_the_simulators_modes(name):
    """The cell model's plant (tip inertias, the joints' friction through X B Xᵀ, the grasp
    springs at O_a, the object's spatial inertia) has the eigenvalues of the Pinocchio plant
    linearised by finite differences: two independent formulations (task space at the grasp
    point against joint space through ABA). Joint speeds +0: the Coulomb slope Tc+/w at rest,
    the largest damping the loop model uses. Tolerance 1e-6 relative: the central
    differences' truncation at ε = 1e-7 (measured 1e-10)."""
    system = load_system(name)
    grasp = PlantProfile.realistic().grasp
    want = _sorted(_simulator_linearisation(system, grasp))
    op = lm.Operating(
        object_factor=1.0,
        friction_factor=1.0,
        grasp=grasp,
        joint_speeds=tuple(np.full(m.arm.n, 1e-300) for m in system.arms),
    )
    got = _sorted(np.linalg.eigvals(cm.cell_loop(system, GAINS["track"], op).A_plant))
    assert len(got) == len(want)
    scale = np.maximum(np.abs(want), 1.0)
    assert np.max(np.abs(got - want) / scale) < 1e-6
    # the modes span the friction-damped rest (real poles) and the grasp's resonances
    assert np.max(np.abs(want.imag)) > 1e3 and np.sum(np.abs(want.imag) > 1.0) >= 12


@pytest.mark.parametrize("latency", [2, 3, 5])
@pytest.mark.parametrize("omega", [158.0, 485.0])
def test_directional_loop_is_force_loops_loop_without_observer_and_friction(latency, omega):
    """``loop_model.SampledLoop`` reads its matrices off the runtime's order of operations;
    ``force_loop.Loop`` composes transfer functions. Without the observer and friction they
    are the same loop: the same margins and (the observer state pinned at zero) the same
    spectral radius."""
    kf, ki = GAINS["track"].kf_internal[0], GAINS["track"].ki_internal[0]
    old = fl.internal_loop(kf, ki, fl.low_pass(10.0, 1, fl.T_S), omega, 0.1, latency)
    new = lm.SampledLoop(
        lm.mode_direction(omega, 0.1), lm.Feedback(fl.T_S, latency, kf, ki, wrist_hz=10.0)
    )
    a, b = fl.margins(old), fl.margins(new)
    assert b.gm_db == pytest.approx(a.gm_db, abs=1e-6)
    assert b.pm_deg == pytest.approx(a.pm_deg, abs=1e-6)
    assert new.radius() == pytest.approx(old.radius(), abs=1e-9)


def test_observer_cancels_a_constant_plant_input_disturbance():
    """A constant torque at the plant input: without the observer the spring takes it all
    (static gain 1); with the observer on the estimate converges to it and the spring force
    to zero — the observer is an integral action on the input disturbance."""
    T = fl.T_S

    def settled(dob_hz):
        loop = lm.SampledLoop(
            lm.mode_direction(100.0, 0.1, b=5.0),
            lm.Feedback(T, 2, wrist_hz=10.0, velocity_tau=0.005, dob_hz=dob_hz),
        )
        s = np.zeros(loop.n)
        for _ in range(int(4.0 / T)):
            applied = loop.step(s)[1]
            s, _ = loop.step(s, applied + 1.0)
        return float(loop._C[0] @ s[loop._layout["plant"]]), loop.stable()

    f_off, stable_off = settled(0.0)
    f_on, stable_on = settled(3.0)
    assert stable_off and stable_on
    assert f_off == pytest.approx(1.0, abs=1e-9)
    assert abs(f_on) < 1e-6


def test_cell_law_settles_where_its_statics_say():
    """The law's wiring through U⁻ᵀ, W⁺ and V, checked by its statics: a constant force d on
    hand 0 only (the observer off, so that the law itself must answer it) settles with the
    internal PI driving every f_r to zero — both grasp springs then carry nothing, the object
    at rest without gravity — and the pose PD holding the object where
    Σ_i (Λ_i + M_a/r) diag(K_p) z_a = d (each hand's H Ψ row (Λ_i + M_a/r) x_p,a, summed)."""
    system = load_system("dual_puma560_rod")
    g = dataclasses.replace(GAINS["track"], dob_hz=0.0)
    op = lm.Operating.of_profile(PlantProfile.realistic())
    loop = cm.cell_loop(system, g, op)
    d = np.zeros(12)
    d[:6] = [3.0, -2.0, 1.0, 0.2, 0.1, -0.3]
    s = np.zeros(loop.n)
    for _ in range(int(60.0 / fl.T_S)):
        applied = loop.step(s)[1]
        s, _ = loop.step(s, applied + d)
    y = loop._C @ s[loop._layout["plant"]]
    f, x = y[:12].reshape(2, 6), y[12:24].reshape(2, 6)
    assert np.max(np.abs(f)) < 1e-6 * np.max(np.abs(d))
    lam = loop._lam
    M = sum(lam) + loop.model_object
    z_a = np.linalg.solve(M @ np.diag(loop.law.kp), d[:6])
    assert np.allclose(x.mean(axis=0), z_a, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("ki_z", [0.0, 800.0])
def test_object_wrench_is_held_by_the_pose_law_not_the_observers(ki_z):
    """A constant wrench w on the object (what the law's object model misses: the identified
    payload's residual), the observers on: they estimate what the hands' own dynamics miss
    with the wrist wrench measured, so at rest they see nothing (F_i = f_i) and the pose PD
    alone holds it, Σ_i (Λ_i + M_a/r) diag(K_p) z_a = w, a static error; the pose integral
    (K_iz = 2 s⁻¹ K_p: its slowest pole near −K_iz/K_p, settled well within 60 s) takes it to
    zero."""
    system = load_system("dual_puma560_rod")
    g = dataclasses.replace(GAINS["track"], dob_hz=3.0, ki_z=(ki_z, ki_z))
    op = lm.Operating.of_profile(PlantProfile.realistic())
    loop = cm.cell_loop(system, g, op)
    assert loop.stable()
    w = np.array([3.0, -2.0, 1.0, 0.2, 0.1, -0.3])
    s = np.zeros(loop.n)
    P = loop._layout["plant"]
    for _ in range(int(60.0 / fl.T_S)):
        s, _ = loop.step(s)
        s[P] += loop._Bd_object @ w
    y = loop._C @ s[P]
    x = y[12:24].reshape(2, 6)
    dob = s[loop._layout["dob"]]
    assert np.max(np.abs(dob)) < 1e-6 * np.max(np.abs(w))  # unseen by the observers
    if ki_z == 0.0:
        M = sum(loop._lam) + loop.model_object
        z_a = np.linalg.solve(M @ np.diag(loop.law.kp), w)
        # the grasp springs' deflection under w (1e-6 of it) apart
        assert np.allclose(x.mean(axis=0), z_a, rtol=1e-4, atol=1e-12)
        assert np.max(np.abs(z_a)) > 1e-5
    else:
        assert np.max(np.abs(x.mean(axis=0))) < 1e-9
