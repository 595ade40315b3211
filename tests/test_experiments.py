"""The paper's experiments in closed loop: the C runtime (law (7), 7 ms zero-order hold) on the
simulated dual PUMA 560 (generator.simulation.closed_loop), against the issue's targets.

The runs are the full experiments (track 10 s, press 3 s, surface 7 s: about 1-3 s of wall
time each, RK4 at 1 ms), so the thresholds are exactly the issue's:
- track: position RMS ≤ 1 mm, orientation RMS ≤ 0.2°, internal force RMS ≤ 0.5 N, internal
  moment RMS ≤ 0.05 N m (measured 0.40 mm, 0.041°, 0.40 N, 0.039 N m);
- press: |F_n − 20 N| ≤ 0.2 N for t ≥ 1 s, internal force RMS ≤ 0.5 N (measured 0.005 N,
  0.05 N);
- surface, smooth: |F_n − 9.8 N| ≤ 0.5 N while sliding, internal force RMS ≤ 0.5 N (measured
  0.21 N, 0.04 N); rough: bounded (≤ 15 N, measured 6.7 N), never losing contact, and within
  0.5 N over the last second at rest (measured 0.012 N);
- control experiment (track, force terms off): internal force RMS > 5 N and > 10 × the
  force-on value (measured 12.5 N vs 0.40 N), with the same motion errors.
Plus the adapter's conventions (h_d = [f_e; 0] with f_e the object's force ON the
environment, R_e the surface's normal frame), the gain vectors, the internal loop's stability
limit K_i T < 2, the metrics on synthetic data and the CLI's files.
"""

import dataclasses
import json

import numpy as np
import pytest

from generator.description.system import load_system
from generator.simulation import Press, Roughness, Scenario, Surface, experiment_by_name
from generator.simulation.control.runtime_controller import (
    GAINS,
    IDEAL_GAINS,
    RuntimeController,
    surface_frame,
)
from generator.simulation.experiments import metrics as mt
from generator.simulation.experiments.closed_loop import simulate

SYSTEM = load_system("dual_puma560_rod")
_CACHE = {}


def closed_loop(name: str, force_terms: bool = True, friction: str | None = None, **overrides):
    """simulate() once per configuration in this test session (friction: what the runtime
    compensates, ``closed_loop.simulate``'s; None its default, the description's here)."""
    key = (name, force_terms, friction, tuple(sorted((k, repr(v)) for k, v in overrides.items())))
    if key not in _CACHE:
        scenario = Scenario(SYSTEM, experiment_by_name(name, **overrides))
        res, ctrl = simulate(SYSTEM, scenario, force_terms=force_terms, friction=friction)
        _CACHE[key] = (res, scenario, mt.compute(res, scenario))
    return _CACHE[key]


def assert_targets(m, name, rough=False):
    rows = mt.targets(m, name, rough=rough)
    assert rows, name
    failed = [t.row() for t in rows if not t.passed]
    assert not failed, "\n".join(failed)


# --------------------------------------------------------------------------------------------
# The experiments against the targets


def test_track_meets_the_targets():
    res, _, m = closed_loop("track")
    assert_targets(m, "track")
    assert m["position_rms_mm"] <= 1.0 and m["orientation_rms_deg"] <= 0.2
    assert m["internal_force_rms_N"] <= 0.5 and m["internal_moment_rms_Nm"] <= 0.05
    # it really moved: 0.1 m line, 0.1 m circle, 20° rotation
    assert np.ptp(res["p_a"][:, 0]) > 0.09 and np.ptp(res["p_a"][:, 2]) > 0.09
    assert np.degrees(np.ptp(res["phi_a"][:, 2])) > 19.0
    assert m["max_drift_position_m"] < 1e-6


def test_press_meets_the_targets():
    res, _, m = closed_loop("press")
    assert_targets(m, "press")
    late = res["t"] >= 1.0
    np.testing.assert_allclose(res["contact_force"][late], 20.0, atol=0.2)
    # the sign convention: f_e (object on scale) points down, the scale pushes up
    assert np.all(res["f_e"][late, 2] < -19.8)


def test_smooth_surface_meets_the_targets():
    res, scenario, m = closed_loop("surface")
    assert_targets(m, "surface")
    exp = scenario.experiment
    sliding = (res["t"] >= exp.slide_start) & (res["t"] <= exp.slide_start + exp.slide_time)
    np.testing.assert_allclose(res["contact_force"][sliding], 9.8, atol=0.5)
    assert np.ptp(res["p_e"][:, 0]) > 0.19  # one wavelength slid
    assert np.ptp(res["p_e"][:, 2]) > 0.009  # over the ±5 mm sinusoid


def test_surface_feeds_the_paths_normal_acceleration_forward():
    """The surface's gains feed the path's acceleration along the normal forward (``Gains.
    ff_force_dirs``, the runtime's H Psi_bar du_d): without it the contact error carries the
    cell's inertia along z times that acceleration (the fit's coefficient: tens of kg, the arms'
    task-space mass), with it that component is gone. The coefficient is a least-squares fit of
    the sliding error on [du_d,z, u_d,z, 1]; its size without the term is the dual PUMA's
    (30.7 kg measured on the modern hardware's realistic cell). The realistic cell's gains on
    the ideal plant: they have no contact integral, which on the ideal gains takes most of the
    inertial part away by itself (0.3 kg left without the term). Measured: 31.8 kg and a largest
    sliding error of 1.21 N without the term, 0.79 kg and 0.088 N with it."""
    assert IDEAL_GAINS["surface"].ff_force_dirs and GAINS["surface"].ff_force_dirs
    assert not IDEAL_GAINS["press"].ff_force_dirs and not GAINS["press"].ff_force_dirs

    def inertial_part(gains):
        scenario = Scenario(SYSTEM, experiment_by_name("surface"))
        res, _ = simulate(SYSTEM, scenario, gains=gains)
        exp = scenario.experiment
        t = res["t"]
        sliding = (t >= exp.slide_start) & (t <= exp.slide_start + exp.slide_time)
        X = np.c_[res["du_d"][:, 2], res["u_d"][:, 2], np.ones(len(t))][sliding]
        coef, *_ = np.linalg.lstsq(X, res["contact_force"][sliding] - 9.8, rcond=None)
        return abs(coef[0]), np.ptp(res["du_d"][sliding, 2])

    on, span = inertial_part(GAINS["surface"])
    off, _ = inertial_part(dataclasses.replace(GAINS["surface"], ff_force_dirs=False))
    assert span > 0.05  # the path does accelerate along z (±0.036 m/s² over the sinusoid)
    assert off > 10.0, off  # without the term the error has an inertial part
    assert on < 0.2 * off, (on, off)


def test_rough_surface_is_bounded_and_settles_at_rest():
    res, scenario, m = closed_loop("surface", roughness=Roughness())
    assert_targets(m, "surface", rough=True)
    assert m["contact_error_max_N"] > 1.0  # the roughness does disturb (it is on)
    assert m["contact_error_stop_max_N"] <= 0.5
    exp = scenario.experiment
    rest = res["t"] > exp.slide_start + exp.slide_time + 0.5
    assert np.abs(res["f_r"][rest]).max() < 0.05  # the internal wrench settles too


def test_control_experiment_force_terms_off_gives_a_large_internal_force():
    """The paper's control experiment: its law has no friction compensation, so the plant's
    friction is the model error the internal force loop answers (with the description's friction
    compensated, exact on the ideal plant, the internal force stays near 0.5 N either way)."""
    _, _, on = closed_loop("track", friction="none")
    res, _, off = closed_loop("track", force_terms=False, friction="none")
    assert off["internal_force_rms_N"] > 5.0
    assert off["internal_force_rms_N"] > 10.0 * on["internal_force_rms_N"]
    assert off["internal_moment_rms_Nm"] > 10.0 * on["internal_moment_rms_Nm"]
    # the same motion: the force terms act on the internal wrench only (S_e = I here)
    assert off["position_rms_mm"] == pytest.approx(on["position_rms_mm"], rel=1e-3)
    assert off["orientation_rms_deg"] == pytest.approx(on["orientation_rms_deg"], rel=1e-3)
    np.testing.assert_array_equal(res["h_d"][:, 6:], 0.0)


# --------------------------------------------------------------------------------------------
# The adapter


def test_gain_vectors_and_force_terms_off():
    g = IDEAL_GAINS["press"]
    v = g.vectors(SYSTEM.r)
    assert all(x.shape == (12,) for x in v.values())
    np.testing.assert_array_equal(v["kp"], np.r_[[g.kp[0]] * 3, [g.kp[1]] * 3, [0.0] * 6])
    np.testing.assert_array_equal(v["ki"][6:], [g.ki_internal[0]] * 3 + [g.ki_internal[1]] * 3)
    off = g.without_force_terms().vectors(SYSTEM.r)
    for name in ("kf", "ki", "kv"):
        assert np.all(off[name] == 0.0)
    np.testing.assert_array_equal(off["kp"], v["kp"])


def test_adapter_feeds_the_runtime_the_paper_conventions():
    scenario = Scenario(SYSTEM, Press())
    ctrl = RuntimeController(scenario)
    c = ctrl.ctrl
    assert list(c.s_e) == [1, 1, 0, 1, 1, 1] and list(c.s_i) == [0] * 6
    np.testing.assert_array_equal(c.kp[6:], 0.0)  # the internal block is force controlled
    st = scenario.start_state()
    from generator.simulation.plant.pinocchio_plant import Plant

    plant = Plant(SYSTEM, environment=scenario.environment)
    q, v = plant.state(st.q, st.qd)
    f_h = plant.measure(q, v, plant.hold_torque(st.q)).f_h
    seen = {}
    step = c.step

    def spy(*args):
        seen["h_d"] = np.array(args[6])
        return step(*args)

    c.step = spy
    try:
        ctrl(2.0, st.q, st.qd, f_h)
    finally:
        del c.step
    np.testing.assert_allclose(seen["h_d"], np.r_[0, 0, -20.0, np.zeros(9)])
    np.testing.assert_allclose(c.R_e, np.eye(3))


def test_surface_frame_is_the_nominal_normal_frame():
    scenario = Scenario(SYSTEM, Surface(roughness=Roughness()))
    env = scenario.environment
    for x in np.linspace(env.x0, env.x0 + 0.2, 7):
        R, n = surface_frame(env, x)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 2], n)
        dh = env.profile(x, rough=False)[1]
        np.testing.assert_allclose(n, np.array([-dh, 0, 1]) / np.hypot(1, dh))
        assert R[:, 0] @ np.array([1.0, 0.0, dh]) > 0  # x_e along the surface's tangent
    # the start is at the rising zero crossing: the steepest slope, 2πA/λ ≈ 9°
    R0, _ = surface_frame(env, env.x0)
    assert np.degrees(np.arccos(R0[2, 2])) == pytest.approx(
        np.degrees(np.arctan(2 * np.pi * 0.005 / 0.2)), rel=1e-9
    )


def test_surface_run_turns_the_contact_frame_and_pushes_along_the_normal():
    res, scenario, _ = closed_loop("surface")
    R_e = res["R_e"]
    tilt = np.degrees(np.arccos(np.clip(R_e[:, 2, 2], -1, 1)))
    assert tilt.max() > 8.0  # follows the ±9° slope
    # desired push along −n with |f_e| = F(t): the runtime's measured f_e agrees
    n = R_e[:, :, 2]
    fe_normal = -np.einsum("ki,ki->k", res["h_c"][:, :3], n)
    late = res["t"] > 1.0
    np.testing.assert_allclose(fe_normal[late], res["contact_force"][late], atol=0.05)


def test_internal_loop_stability_limit():
    """The internal wrench responds to torque algebraically, so with the sample delay the PI
    loop is z² + (K_f + K_i T − 1) z − K_f = 0: with K_f = 0 stable iff K_i T < 2
    (K_i < 286 s⁻¹ at 7 ms). 270 s⁻¹ holds, 300 s⁻¹ diverges within 2.5 s of the track, until
    the runtime's default torque limits (the PUMA 560's, from the arm preset) bound it: it
    saturates, and its internal force RMS is then some 30 N instead of growing without end."""
    scenario = Scenario(SYSTEM, "track")
    rms, saturated = {}, {}
    for ki in (270.0, 300.0):
        g = dataclasses.replace(IDEAL_GAINS["track"], ki_internal=(ki, ki))
        res, _ = simulate(SYSTEM, scenario, g, duration=2.5)
        rms[ki] = mt.compute(res, scenario)["internal_force_rms_N"]
        saturated[ki] = int(np.sum(res["ctrl_status"] & 1))
    assert rms[270.0] < 0.5 and saturated[270.0] == 0
    assert rms[300.0] > 20.0 and saturated[300.0] > 0


# --------------------------------------------------------------------------------------------
# Metrics and CLI


def test_metrics_on_synthetic_data():
    scenario = Scenario(SYSTEM, "track")
    K = 100
    t = np.arange(K) * 0.007
    z_d = np.zeros((K, 12))
    p_a = np.zeros((K, 3))
    p_a[:, 1] = 1e-3  # 1 mm off in y
    phi = np.zeros((K, 3))
    phi[:, 2] = np.radians(0.1)
    f_r = np.zeros((K, 6))
    f_r[:, 0], f_r[:, 1] = 0.3, 0.4  # |f| = 0.5 N
    f_r[::2, 5] = 0.02
    res = {
        "t": t,
        "p_a": p_a,
        "z_d": z_d,
        "phi_a": phi,
        "f_r": f_r,
        "p_e": p_a,
        "dt_ctrl": np.array(0.007),
        "max_drift_position": np.array(0.0),
    }
    m = mt.compute(res, scenario)
    assert m["position_rms_mm"] == pytest.approx(1.0)
    assert m["orientation_rms_deg"] == pytest.approx(0.1)
    assert m["internal_force_rms_N"] == pytest.approx(0.5)
    assert m["internal_moment_rms_Nm"] == pytest.approx(0.02 / np.sqrt(2))


def test_cli_writes_csv_png_and_metrics(tmp_path, capsys):
    import argparse

    from generator.simulation.experiments.cli import add_simulate_parser

    parser = argparse.ArgumentParser(prog="multiarm")
    add_simulate_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(
        ["simulate", "press", "--duration", "0.35", "--out", str(tmp_path), "--json", "-q"]
    )
    rc = args.func(args)
    report = json.loads(capsys.readouterr().out)
    # 0.35 s ends before the press target's window opens: the run cannot be judged, which is
    # a failure of the targets (exit 1), never a pass
    assert rc == 1
    assert not report["passed"]
    for name in ("press.csv", "press.png", "metrics.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert (tmp_path / "press.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert report["experiment"] == "press" and report["gains"]["kv"] == list(GAINS["press"].kv)
    header = (tmp_path / "press.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t" and "contact_force" in header and "f_r_0" in header
    assert len((tmp_path / "press.csv").read_text().splitlines()) == 1 + 50
