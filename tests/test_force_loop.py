"""The force-loop analysis (generator.simulation.control.force_loop): discretisation, margins,
region, and the chosen gains inside it with their stated margins."""

import math

import numpy as np
import pytest

from generator.simulation.control import force_loop as fl


@pytest.mark.parametrize("kf,ki", [(0.0, 200.0), (0.5, 50.0), (0.9, 10.0)])
def test_rigid_loop_reproduces_closed_loop_polynomial(kf, ki):
    # closed_loop.py: z² + (K_f + K_i T − 1) z − K_f for the algebraic grasp, one sample
    want = np.roots([1.0, kf + ki * fl.T_S - 1.0, -kf])
    got = fl.rigid_loop(kf, ki, latency=1).poles()
    assert np.allclose(
        np.sort_complex(got[np.abs(got) > 1e-9]),
        np.sort_complex(want[np.abs(want) > 1e-9]),
        atol=1e-9,
    )
    assert np.allclose(
        np.sort_complex(np.roots(fl.rigid_characteristic(kf, ki, 1))),
        np.sort_complex(want),
        atol=1e-12,
    )
    # latency 2: z³ − z² + (K_f + K_i T) z − K_f
    got2 = np.sort_complex(fl.rigid_loop(kf, ki, latency=2).poles())
    want2 = np.sort_complex(np.roots([1.0, -1.0, kf + ki * fl.T_S, -kf]))
    assert np.allclose(got2, want2, atol=1e-8)


def test_rigid_integral_gain_margin_analytic():
    # pure integral, rigid, d = 1: L = K_i T/(z − 1) crosses −1 at z = −1 with |L| = K_i T/2
    ki = 100.0
    m = fl.margins(fl.rigid_loop(0.0, ki, latency=1))
    assert m.gm_db == pytest.approx(20 * math.log10(2.0 / (ki * fl.T_S)), abs=0.01)
    assert m.w_pc == pytest.approx(math.pi / fl.T_S, rel=1e-3)
    # gain crossover where K_i T = |e^{jθ} − 1| = 2 sin(θ/2), PM = 90° − θ/2
    th = 2 * math.asin(ki * fl.T_S / 2)
    assert m.pm_deg == pytest.approx(90 - math.degrees(th) / 2, abs=0.05)
    # the stability limit K_i T < 2 of the docstring
    assert fl.rigid_loop(0.0, 1.99 / fl.T_S).stable()
    assert not fl.rigid_loop(0.0, 2.01 / fl.T_S).stable()


def test_zoh_of_a_fast_lag_tends_to_one_sample():
    # the rigid limit: the ZOH equivalent of a/(s + a) → z⁻¹ as a → ∞
    a = 1e5
    G = fl.zoh(np.array([[-a]]), np.array([[a]]), np.array([[1.0]]))
    th = np.array([0.3, 1.0, 2.5])
    assert np.allclose(G.freq(th)[:, 0, 0], np.exp(-1j * th), atol=1e-6)


def test_filter_matches_runtime_difference_equation():
    fc = 10.0
    a = 1 - math.exp(-2 * math.pi * fc * fl.T_S)
    ss = fl.low_pass(fc).ss()
    x = np.random.default_rng(0).standard_normal(50)
    y_ss, s = [], np.zeros(ss.n)
    for xk in x:
        y_ss.append((ss.C @ s + ss.D[:, 0] * xk)[0])
        s = ss.A @ s + ss.B[:, 0] * xk
    y, prev = [], 0.0
    for xk in x:
        prev = prev + a * (xk - prev)
        y.append(prev)
    assert np.allclose(y_ss, y, atol=1e-12)


def test_todays_gains_fail_on_the_compliant_delayed_plant():
    # the observation: K_i T = 1.4 (internal) and K_p = 4900 are unstable there
    assert not all(lp.stable() for lp in fl.internal_loops(0.0, 200.0, latency=2))
    assert not fl.position_loop(4900.0, 140.0, latency=2).stable()


def test_chosen_gains_meet_margins_at_two_samples():
    """The shipped force-loop gains (internal and contact) meet the issue's margins, GM ≥ 6 dB
    and PM ≥ 45°, at the default compliance with two samples of delay. The position loop is
    held to GM ≥ 6 dB and PM ≥ 30° (``POSITION_PM_MIN_DEG``): the realistic cell's unmodelled
    friction, only partly removed by the disturbance observer, needs its stiffness (K_p 400;
    at the 45° design, K_p 300 and no observer, it gave 1.6 mm RMS against the 1 mm target).
    The velocity is estimated as the profile's encoders do (difference and 5 ms low-pass)."""
    margins = fl.chosen_margins(latency=2)
    for name in ("internal", "contact"):
        m = margins[name]
        assert m.stable, name
        assert m.gm_db >= fl.GM_MIN_DB, (name, m)
        assert m.pm_deg >= fl.PM_MIN_DEG, (name, m)
    m = margins["position"]
    assert m.stable and m.gm_db >= fl.GM_MIN_DB and m.pm_deg >= fl.POSITION_PM_MIN_DEG, m
    # the coupled two-hand internal loop (no modal assumption) is stable too
    c = fl.CHOSEN
    sys = fl.internal_mimo(c["kf_internal"], c["ki_internal"], fl.low_pass(fl.FILTER_CUTOFF_HZ))
    assert np.max(np.abs(np.linalg.eigvals(sys.A))) < 1.0


def test_velocity_low_pass_is_the_encoders_estimator():
    """The loops' velocity path (backward difference, then ``velocity_low_pass`` as a ``Filter``
    in state-space form) equals the plant's encoder model (``profile.EncoderReader``, a recursion on
    the samples) on the same samples, exact encoders: one estimator, written twice."""
    from generator.simulation.plant.profile import REALISTIC_VELOCITY_FILTER, Encoders

    tau = REALISTIC_VELOCITY_FILTER
    assert tau == fl.VELOCITY_TAU
    rng = np.random.default_rng(3)
    theta = np.cumsum(rng.normal(size=200)) * 1e-3
    reader = Encoders(resolution=0.0, filter_time=tau).reader(fl.T_S)
    want = [reader.read(np.array([th]), np.array([0.0]))[1][0] for th in theta]
    est = fl.backward_difference().then(fl.velocity_low_pass(tau).ss())
    # states [θ_{k−1}, the filter's (its output y_{k−1} / α)]; the reader starts at rest:
    # θ_{−1} = θ_0, y 0
    s, got = np.array([theta[0], 0.0]), []
    for th in theta:
        got.append((est.C @ s + est.D[:, 0] * th)[0])
        s = est.A @ s + est.B[:, 0] * th
    assert np.allclose(got, want, rtol=0, atol=1e-12)


def test_position_margins_count_the_velocity_low_pass():
    """The 5 ms low-pass costs the position loop phase at its crossover (≈ 42 rad/s: about
    12°); the gains before the loop model counted it (K_p 600, K_d 50) miss the floors with
    it, the shipped ones keep them."""
    bare = fl.chosen_margins(latency=2, velocity_tau=0.0)["position"]
    real = fl.chosen_margins(latency=2)["position"]
    assert real.pm_deg < bare.pm_deg - 8.0 and real.gm_db < bare.gm_db
    assert real.meets(fl.GM_MIN_DB, fl.POSITION_PM_MIN_DEG), real
    old = dict(fl.CHOSEN, kp=(600.0, 600.0), kd=(50.0, 50.0))
    m = fl.chosen_margins(latency=2, chosen=old)["position"]
    assert m.stable and not m.meets(fl.GM_MIN_DB, fl.POSITION_PM_MIN_DEG), m
    with pytest.raises(ValueError, match="velocity_tau"):
        fl.velocity_low_pass(-1.0)


def test_chosen_gains_inside_region_boundary():
    c, fc = fl.CHOSEN, fl.FILTER_CUTOFF_HZ
    lim = fl.ki_limit("internal", c["kf_internal"][0], fc, latency=2)
    assert c["ki_internal"][0] < lim / 2  # inside, with at least the 6 dB factor
    lim_c = fl.ki_limit("contact", c["kf"][0], fc, latency=2)
    assert c["ki"][0] < lim_c
    reg = fl.stability_region(
        "internal",
        2,
        kf=[c["kf_internal"][0]],
        ki=[c["ki_internal"][0]],
        cutoff=[fc],
        boundary=False,
    )
    assert reg.stable.all() and reg.meets.all()


def test_internal_noise_within_target():
    c = fl.CHOSEN
    f, m = fl.internal_noise_rms(
        c["kf_internal"], c["ki_internal"], fl.low_pass(fl.FILTER_CUTOFF_HZ)
    )
    assert f < 1.0 and m < 0.1


def test_boundary_moves_inward_with_delay():
    # rigid grasp: K_i T < 2 − 2K_f at d = 1; the d = 2 limit is smaller
    k1 = [fl.rigid_loop(0.2, ki, 1).stable() for ki in (100, 150, 200)]
    k2 = [fl.rigid_loop(0.2, ki, 2).stable() for ki in (100, 150, 200)]
    assert k1 == [True, True, True] and k2 == [True, False, False]
    # contact loop (well-damped scale mode): K_i,max shrinks with each sample
    lims = [fl.ki_limit("contact", 0.3, 10.0, d) for d in (1, 2, 3)]
    assert lims[0] > lims[1] > lims[2]
