"""The tracking term (control.tracking): the reference path, the link sources, the response.

Each quantity is checked by another route than the module's: the path's accelerations by
differences of its velocities and its angles by the forward kinematics; the per-link torques
by Pinocchio's RNEA of the whole arm (the regressor columns must add up to it); the held,
sampled response by stepping the cell's own law (``CellLoop._controller_update``) period by
period with the references."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from generator.description.system import load_system
from generator.reference.models import arm_model
from generator.simulation.control import payload_residual, tracking
from generator.simulation.control.cell_model import cell_loop
from generator.simulation.control.gain_rule import derive
from generator.simulation.control.loop_model import Operating, cell_directions
from generator.simulation.experiments.scenarios import Scenario, reachable
from generator.simulation.plant.profile import PlantProfile

SYSTEM = "dual_puma560_rod"


@pytest.fixture(scope="module")
def setting():
    system = load_system(SYSTEM)
    scenario = Scenario(system, reachable(system, "track")[0])
    return system, scenario, scenario.reference_path(400)


def test_path_is_the_references_joint_path(setting):
    system, scenario, path = setting
    dt = path.t[1] - path.t[0]
    for i, m in enumerate(system.arms):
        # accelerations against central differences of the velocities (25 ms steps): within
        # 0.1 % of the largest where the motion is smooth (the median sample), within 4 % next
        # to a segment's end, where the quintic's jerk jumps and the difference straddles it
        fd = (path.qd[i][2:] - path.qd[i][:-2]) / (2 * dt)
        scale = np.abs(path.qdd[i]).max()
        assert scale > 0.1
        err = np.abs(path.qdd[i][1:-1] - fd).max(axis=1)
        assert np.median(err) < 1e-3 * scale
        assert err.max() < 0.04 * scale
        # the angles put the hand where the reference puts the object (IK's 1e-10 tolerance)
        model = arm_model(m.arm)
        data = model.createData()
        for k in (0, 100, 200, 300):
            mo = scenario.motion(float(path.t[k]))
            pin.framesForwardKinematics(model, data, path.q[i][k])
            T_h = m.base @ data.oMf[model.getFrameId("hand")].homogeneous @ m.grasp
            np.testing.assert_allclose(T_h[:3, 3], mo.p, atol=1e-8)


def test_link_sources_add_up_to_the_arms_inverse_dynamics(setting):
    system, _, path = setting
    profile = PlantProfile.realistic()
    cd = cell_directions(system)
    src = tracking.mismatch_sources(system, path, profile, cd.X)
    # the tips' 6r and the object's 6 (none: the links' errors act at the joints)
    assert src.forces.shape == (len(path.t), 6 * system.r + 6, sum(m.arm.n for m in system.arms))
    assert not src.forces[:, 6 * system.r :].any()
    np.testing.assert_allclose(src.sigma, profile.mismatch.link_mass / np.sqrt(3.0))
    col = 0
    for i, m in enumerate(system.arms):
        model = arm_model(m.arm, tuple(m.base[:3, :3].T @ [0.0, 0.0, -9.81]), False)
        data = model.createData()
        Xinv = np.linalg.pinv(np.asarray(cd.X[i]))
        for k in (0, 150, 320):
            tau = pin.rnea(model, data, path.q[i][k], path.qd[i][k], path.qdd[i][k])
            f = src.forces[k, 6 * i : 6 * i + 6, col : col + m.arm.n].sum(axis=1)
            # the tips' forces back to torques (X is square and invertible on six joints)
            np.testing.assert_allclose(Xinv @ f, tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
        col += m.arm.n


@pytest.mark.parametrize("period", [0.007, 0.002])
def test_response_equals_the_law_stepped_with_its_references(setting, period):
    """The references' drive, and one draw δ of the sources (the links' and the payload
    residual's) through the quadratic forms, against the law stepped with the references, the
    draw's tip forces and its wrench on the object, Σ δ_k F_k."""
    system, _, path = setting
    profile = PlantProfile.realistic()
    gains = derive(system, "track", profile, period=period).gains
    cd = cell_directions(system)
    cell = cell_loop(system, gains, Operating.of_profile(profile, period), cd=cd)
    got = tracking.tracking_response(cell, path)
    src = tracking.mismatch_sources(system, path, profile, cd.X)
    forces, sigma = payload_residual.residual_sources(
        system, path, payload_residual.residual_covariance(system, profile)
    )
    assert len(sigma) == 4  # mass and centre of mass: all four seen by the five poses
    src = src.joined(forces, sigma, normal=True)
    with_links = tracking.tracking_response(cell, path, src)
    delta = np.random.default_rng(3).uniform(-0.1, 0.1, src.forces.shape[2])
    delta[-4:] = [3.0, -2.0, 1.0, 2.5]  # the residual's (its σ are ~1e-3 kg, kg m)
    drawn = src.forces @ delta  # (k, 6r + 6): this draw's tip forces and object wrench
    # the same loop stepped one period at a time, the references held as the module holds
    # them (over the periods of HOLD_S), the plant advanced with its own Ad, Bd
    h = max(1, int(round(tracking.HOLD_S / period)))
    times = np.arange(0.0, path.t[-1] + 1e-12, h * period)
    refs = np.hstack([path.object_pose, path.object_twist, path.object_acc])
    L, n6 = cell._layout, 6 * system.r

    def stepped(links: bool) -> tuple[np.ndarray, np.ndarray]:
        s = np.zeros(cell.n)
        pose, internal = np.zeros(6), np.zeros(6 * (system.r - 1))
        for t in times:
            ref = np.array([np.interp(t, path.t, refs[:, c]) for c in range(18)])
            w = np.array([np.interp(t, path.t, drawn[:, c]) for c in range(n6 + 6)])
            pose += (s[n6 : n6 + 6] - ref[:6]) ** 2
            f = (cell._C[:n6] @ s[L["plant"]]).reshape(system.r, 6)  # the springs' wrenches
            internal += ((f[:-1] - f[-1]).reshape(-1)) ** 2  # as metrics: f_i − f_r
            for _ in range(h):
                nxt, applied = cell._controller_update(cell._C @ s[L["plant"]], s, ref)
                p = applied + w[:n6] if links else applied  # the links' error at the tips
                nxt[L["plant"]] = cell._Ad @ s[L["plant"]] + cell._Bd @ p
                if links:  # the payload's at the object
                    nxt[L["plant"]] += cell._Bd_object @ w[n6:]
                s = nxt  # (integrals the selection does not use grow unseen: no gain reads them)
        return pose / len(times), internal / len(times)

    pose, internal = stepped(False)
    np.testing.assert_allclose(got.pose, pose, rtol=1e-6, atol=1e-18)
    np.testing.assert_allclose(got.internal.reshape(-1), internal, rtol=1e-6, atol=1e-12)
    assert np.sqrt(pose[:3].sum()) > 1e-5  # the motion does move the pose off its reference
    pose, internal = stepped(True)
    groups = {
        "position": pose[:3].sum(),
        "orientation": pose[3:].sum(),
        "force": internal.reshape(-1, 6)[:, :3].sum(),
        "moment": internal.reshape(-1, 6)[:, 3:].sum(),
    }
    for g, want in groups.items():
        assert with_links.mean_square(g, delta)[0] == pytest.approx(want, rel=1e-6), g


def test_tracking_term_enters_the_prediction(setting):
    system, _, path = setting
    from generator.simulation.control import cell_margins as cmg

    profile = PlantProfile.realistic()
    cd = cell_directions(system)
    gains = derive(system, "track", profile).gains
    cell = cell_loop(system, gains, Operating.of_profile(profile), cd=cd)
    held = cmg.noise_rms(cell, cmg.Disturbances.of_profile(profile, system, cd.cell))
    moving = cmg.noise_rms(
        cell, cmg.Disturbances.of_profile(profile, system, cd.cell, path=path, X=cd.X)
    )
    tr = tracking.tracking_response(cell, path, moving_sources(system, path, profile, cd))
    # the tracking term's mean squares are added to the held cell's, nothing else changes
    assert moving.position**2 == pytest.approx(held.position**2 + tr.pose[:3].sum(), rel=1e-9)
    assert moving.moment**2 == pytest.approx(held.moment**2 + tr.internal[:, 3:].sum(), rel=1e-9)
    assert moving.position > 2.0 * held.position


def moving_sources(system, path, profile, cd):
    """The links' sources and the payload residual's, as ``Disturbances.of_profile`` joins
    them on a realistic profile."""
    forces, sigma = payload_residual.residual_sources(
        system, path, payload_residual.residual_covariance(system, profile)
    )
    return tracking.mismatch_sources(system, path, profile, cd.X).joined(forces, sigma, True)


def test_draws_average_to_the_expectation(setting):
    """The quadratic forms over many uniform draws average to the expected mean square (the
    diagonal sum the response accumulates separately); its percentiles are ordered; the
    draws the quantiles read are uniform of half-width √3 σ for the links and Gaussian of σ
    for the payload residual. 4096 draws of 12 uniform and 4 Gaussian sources: the sample
    mean of a mean square within 5 % (its standard error here is under 1.5 %)."""
    system, _, path = setting
    profile = PlantProfile.realistic()
    cd = cell_directions(system)
    cell = cell_loop(system, derive(system, "track", profile).gains, Operating.of_profile(profile))
    src = moving_sources(system, path, profile, cd)
    tr = tracking.tracking_response(cell, path, src)
    half = np.sqrt(3.0) * src.sigma
    rng = np.random.default_rng(11)
    delta = rng.uniform(-1.0, 1.0, (4096, len(half))) * half
    delta[:, -4:] = rng.standard_normal((4096, 4)) * src.sigma[-4:]
    d = tr.draws
    links, residual = d[:, :-4] / half[:-4], d[:, -4:] / src.sigma[-4:]
    assert np.abs(links).max() <= 1.0 and np.abs(links).max() > 0.99  # uniform, ±√3 σ
    assert np.abs(residual).max() > 2.0  # Gaussian: beyond ±√3 σ in 512 × 4 draws
    np.testing.assert_allclose(residual.std(axis=0), 1.0, rtol=0.15)
    for g in tracking.GROUPS:
        assert tr.mean_square(g, delta).mean() == pytest.approx(tr.expected(g), rel=0.05), g
        assert tr.quantile(g, 0.95) >= tr.quantile(g, 0.5)
