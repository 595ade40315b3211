"""multiarm robustness (generator/simulation/robustness.py): the stability predicate, the margin
logic, a --quick grid through the process pool, and the Dask branch."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from generator.simulation.experiments import robustness as rb


def _result(status=(), t=None, faults=0):
    status = np.asarray(status, dtype=np.int64)
    t = np.arange(status.size) * 0.007 if t is None else np.asarray(t)
    return {"ctrl_status": status, "ctrl_t": t, "faults": np.array(faults)}


GOOD = {"internal_force_rms_N": 0.4, "position_rms_mm": 0.4}


def test_stability_predicate_on_synthetic_results():
    from generator.simulation.experiments.metrics import DAMPED_BIT, SATURATED_BIT

    n = 200  # 1.4 s of 7 ms samples
    calm = np.zeros(n, dtype=np.int64)
    assert rb.stability(_result(calm), GOOD) == (True, [])
    # saturation inside the start-up transient is allowed, after it is not
    early = calm.copy()
    early[: int(rb.TRANSIENT_S / 0.007) - 1] = SATURATED_BIT
    assert rb.stability(_result(early), GOOD)[0]
    late = calm.copy()
    late[100] = SATURATED_BIT | DAMPED_BIT
    ok, why = rb.stability(_result(late), GOOD)
    assert not ok and "saturated" in why[0]
    # a damped (not saturated) step is no instability
    damped = calm.copy()
    damped[100] = DAMPED_BIT
    assert rb.stability(_result(damped), GOOD)[0]
    # faults, unbounded or non-finite errors
    assert not rb.stability(_result(calm, faults=1), GOOD)[0]
    assert not rb.stability(_result(calm), {**GOOD, "internal_force_rms_N": 50.0})[0]
    assert not rb.stability(_result(calm), {**GOOD, "position_rms_mm": 25.0})[0]
    assert not rb.stability(_result(calm), {**GOOD, "internal_force_rms_N": np.nan})[0]
    assert (
        len(
            rb.stability(
                _result(late, faults=2), {"internal_force_rms_N": 1e3, "position_rms_mm": 1e3}
            )[1]
        )
        == 4
    )


def test_margin_logic():
    v = [0, 1, 2, 3]
    assert rb.stable_margin(v, [True, True, False, True])["margin"] == 1
    assert rb.stable_margin(v, [True] * 4)["qualifier"] == ">="
    assert rb.stable_margin(v, [False, True, True, True])["margin"] is None
    # a point the controller rejects ends the grid: the margin is a lower bound
    m = rb.stable_margin(v, [True, True, False, False], [True, True, False, False])
    assert m["margin"] == 1 and m["qualifier"] == ">=" and "rejected" in m["text"]
    assert (
        rb.stable_margin(v, [True, False, False, False], [True, True, False, False])["qualifier"]
        == "="
    )
    c = rb.threshold_crossing([0.0, 1.0, 2.0], [0.2, 0.6, 1.4], [True] * 3, 1.0)
    assert c["qualifier"] == "~" and c["margin"] == pytest.approx(1.5)
    c = rb.threshold_crossing([0.0, 1.0, 2.0], [0.2, 0.6, 0.1], [True, True, False], 1.0)
    assert c["qualifier"] == "between" and c["bracket"] == [1.0, 2.0]
    assert rb.threshold_crossing([0.0, 1.0], [0.2, 0.6], [True] * 2, 1.0)["qualifier"] == ">"
    assert rb.threshold_crossing([0.0, 1.0], [2.0, 3.0], [True] * 2, 1.0)["margin"] is None


def test_profile_variations_start_from_the_realistic_profile():
    base = rb.base_profile()
    p = rb.make_profile(
        {
            "extra_delay": 2,
            "grasp_scale": 0.1,
            "noise_scale": 2.0,
            "object_mass": 0.5,
            "sensor_seed": 7,
        }
    )
    assert p.delay == base.delay + 2
    assert p.grasp.k_t == pytest.approx(0.1 * base.grasp.k_t)
    assert p.grasp.k_r == pytest.approx(0.1 * base.grasp.k_r)
    assert p.sensors.force_std == pytest.approx(2 * base.sensors.force_std)
    assert p.sensors.moment_std == pytest.approx(2 * base.sensors.moment_std)
    assert p.sensors.seed == 7 and p.sensors.bias_force == base.sensors.bias_force
    assert p.mismatch.object_mass == 0.5 and p.mismatch.friction == base.mismatch.friction
    assert rb.make_profile({}) == base
    with pytest.raises(ValueError):
        rb.make_profile({"stiffness": 1.0})
    # points shared by several axes run once: the quick grid is the realistic profile on
    # track and press
    cases = rb.grid_cases(rb.axes(quick=True), quick=True)
    assert sorted(c.experiment for c in cases) == ["press", "track"]
    assert all(c.variation == () and c.duration == rb.QUICK_DURATION for c in cases)
    full = rb.grid_cases(rb.axes())
    # per experiment 6 delays + 7 grasps + 6 noise (track) or payload (press) points, the
    # realistic profile shared by the three axes: 17 each
    assert len(full) == len({c.key for c in full}) == 34


def test_quick_grid_through_the_process_pool(tmp_path, capsys, monkeypatch):
    from generator.cli import main

    monkeypatch.setattr(sys, "argv", ["multiarm"])
    rc = main(["robustness", "--quick", "--jobs", "2", "--out", str(tmp_path), "--json", "-q"])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    assert report["engine"] == "ProcessPoolExecutor(2)" and report["cases"] == 2
    assert set(report["margins"]) == {"delay", "grasp", "noise", "payload"}
    for e in report["margins"].values():
        assert {"question", "parameter", "values", "experiments", "points", "overall"} <= set(e)
        for mg in e["experiments"].values():
            assert {"margin", "qualifier", "text", "physical"} <= set(mg)
    assert set(report["margins"]["delay"]["experiments"]) == {"track", "press"}
    assert set(report["gains"]) == {"track", "press"}  # read from closed_loop at run time
    for f in ("margins.json", "margins.md", "margins.png"):
        assert (tmp_path / f).stat().st_size > 0
    saved = json.loads((tmp_path / "margins.json").read_text())
    assert len(saved["runs"]) == 2
    for r in saved["runs"]:
        assert {"experiment", "stable", "reasons", "metrics", "targets", "wall_s"} <= set(r)
        assert "error" not in r, r.get("error")
        assert r["metrics"]["duration_s"] == pytest.approx(rb.QUICK_DURATION, abs=0.007)
    # merging a report with itself keeps its runs once and its margins
    merged = rb.merge_grids([saved, saved])
    assert merged["cases"] == 2 and merged["margins"] == saved["margins"]
    with pytest.raises(ValueError, match="differ in"):
        rb.merge_grids([saved, {**saved, "plant": "mujoco"}])
    assert saved["design"] == "rule"
    with pytest.raises(ValueError, match="design"):
        rb.merge_grids([saved, {**saved, "design": "synthesis"}])


def test_the_gains_design_reaches_every_case():
    """--gains synthesis: every case of the grid and of the Monte-Carlo carries it (run_case
    sizes its gains with it); one design per report, so it is not in the case's key."""
    axes = rb.axes(False, ("track",), ["delay"])
    cases = rb.grid_cases(axes, design="synthesis")
    assert cases and all(c.design == "synthesis" for c in cases)
    assert all(c.design == "rule" for c in rb.grid_cases(axes))
    draws = rb.montecarlo_cases(2, experiments=("track",), design="synthesis")
    assert [c.design for c in draws] == ["synthesis", "synthesis"]


def _run(force_of_t, t_end=10.0, dt=0.007):
    """A fake run's result: internal force |f_r| = force_of_t(t) along x, no faults."""
    t = np.arange(0.0, t_end, dt)
    f_r = np.zeros((t.size, 6))
    f_r[:, 0] = force_of_t(t)
    z = np.zeros((t.size, 6))
    return {"t": t, "f_r": f_r, "p_a": z[:, :3] + 1e-4, "z_d": z, "faults": 0}


def test_the_strict_predicate_flags_growth_and_bursts_and_passes_a_steady_run():
    """A steady oscillation with a doubled second (the nominal track's shape) is stable; one
    growing by e^(0.3 t) (x 20 over the run: the last window > 3 x the median) is not; a
    burst of 20 x the median in one window is not; the 50 N bound is not what decides."""
    m = {"internal_force_rms_N": 1.0, "position_rms_mm": 0.1}
    steady = _run(lambda t: np.sin(40 * t) * (1.0 + ((t > 4) & (t < 5))))
    growing = _run(lambda t: np.sin(40 * t) * np.exp(0.3 * t))
    burst = _run(lambda t: np.sin(40 * t) * (1.0 + 19.0 * ((t > 6) & (t < 7))))
    assert rb.stability(steady, m) == (True, [])
    ok, why = rb.stability(growing, m)
    assert not ok and any("force grows" in w for w in why)
    ok, why = rb.stability(burst, m)
    assert not ok and any("force bursts" in w for w in why)


def test_dask_branch_without_dask_gives_a_clear_error(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "dask", None)  # import dask... raises ImportError
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    case = rb.Case("track", (), duration=0.014)
    with pytest.raises(rb.EngineError, match=r"dask\[distributed\]"):
        rb.run_cases([case], scheduler="tcp://127.0.0.1:8786")
    from generator.cli import main

    assert main(["robustness", "--quick", "--scheduler", "tcp://127.0.0.1:8786", "-q"]) == 2
    assert "dask[distributed]" in capsys.readouterr().err


def test_dask_local_cluster():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        out = rb.run_cases(
            [
                rb.Case("track", (), duration=0.07),
                rb.Case("track", (("extra_delay", 1.0),), duration=0.07),
            ],
            scheduler=cluster.scheduler_address,
        )
    assert [r["variation"] for r in out] == [{}, {"extra_delay": 1.0}]
    assert all("error" not in r for r in out)


def test_a_case_runs_at_its_period():
    """``Case.period`` (robustness --period): the run's control period, part of the case's
    identity, with the encoders' velocity low-pass timed by it."""
    assert rb.Case("track", (), period=0.001).key != rb.Case("track", ()).key
    cases = rb.grid_cases(rb.axes(quick=True), quick=True, period=0.001)
    assert cases and all(c.period == 0.001 for c in cases)
    profile = rb.timed(rb.base_profile(0), 0.001)
    assert profile.encoders.filter_time == pytest.approx(5e-3 / 7.0)
    (r,) = rb.run_cases([rb.Case("track", (), duration=0.05, period=0.001)])
    assert "error" not in r, r.get("error")
    assert r["period"] == 0.001
    assert r["metrics"]["duration_s"] == pytest.approx(0.05, abs=0.001)


def test_a_period_the_command_cannot_run_is_refused(capsys):
    from generator.cli import main

    assert main(["robustness", "--quick", "--period", "1e-7", "-q"]) == 2
    assert "--period" in capsys.readouterr().err


def test_system_and_axes_options(tmp_path, capsys, monkeypatch):
    """--system runs the cases on another system (its reachable moves, its gain rule), --axes
    keeps only the named axes; an unknown axis or system is one line and exit 2."""
    from generator.cli import main

    monkeypatch.setattr(sys, "argv", ["multiarm"])
    out = ["--quick", "--jobs", "1", "--out", str(tmp_path), "--json", "-q"]
    rc = main(["robustness", "--system", "dual_panda_rod", "--axes", "delay", *out])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    assert report["system"] == "dual_panda_rod" and set(report["margins"]) == {"delay"}
    saved = json.loads((tmp_path / "margins.json").read_text())
    assert all(r["stable"] for r in saved["runs"]), [r["reasons"] for r in saved["runs"]]
    assert main(["robustness", "--axes", "delay,stiffness", *out]) == 2
    assert "unknown axes ['stiffness']" in capsys.readouterr().err
    assert main(["robustness", "--system", "no_such_system", *out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no_such_system" in err
