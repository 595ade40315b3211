"""Smoke run of the benchmark (issue 7): the harness builds, runs and reports numbers.

Nothing here checks how fast anything is. The run is `multiarm bench --quick`: r = 2, 3, a few
repetitions, one callgrind run when valgrind is installed, operation counts, code size and
generation time without the cross compilers. The run asks for the Pinocchio C++ library side
(``--pinocchio``: its one translation unit, about two minutes to compile, is cached in <build
cache>/bench/obj), so the test always checks that Pinocchio and the generated C agree: Pinocchio
is a dependency and Eigen comes with CasADi, so nothing here may skip it (issue 30).
Pinocchio's own code generation (issue 15) is always in the quick run; its contestants are
checked below.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from generator.bench import report
from generator.bench import report_contestants as contestants
from generator.bench import run as bench
from generator.bench.cli import add_bench_parser
from generator.bench.cli import main as bench_main
from generator.description.system import load_system
from generator.reference.models import HAND, arm_model

from helpers import needs

pytestmark = [
    needs("make", "gcc", "g++", reason="the benchmark harness needs make, gcc and g++"),
    pytest.mark.slow,  # the Pinocchio C++ build: minutes (make test-all, CI)
]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "results.json"
    code = bench_main(["--quick", "--pinocchio", "--json", "--save", str(out)])
    assert code == 0
    return json.loads(out.read_text())


def _positive(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_harness_reports_times(results):
    t = results["timing"]["variants"]
    names = {
        "gen",
        "gen_all4",
        "gen_control",
        "gen_step_ring2_puma560",
        "gen_step_ring3_puma560",
        "gen_step_dual_puma560_rod",
        "gen_measure_control_ring2_puma560",
        "x_fused_ring2_puma560",
    }
    assert names <= set(t)
    for name, v in t.items():
        assert _positive(v["median_ns"]), name
        assert v["reps"] == 20 and v["batch"] >= 1


def test_steps_take_the_normal_path(results):
    for name, st in results["timing"]["step_stats"].items():
        assert st["steps"] > 0, name
        assert st["faults"] == 0, name


def test_expanded_kernels_agree(results):
    """The straight-line (expanded) step of the structure group equals the library's step; the
    quick run expands ring2_puma560, so that check must be there. 1e-9: both are the same
    double-precision arithmetic in a different order (observed ~1e-14)."""
    checks = {k: c for k, c in results["timing"]["checks"].items() if k.startswith("structure_")}
    assert set(checks) == {"structure_ring2_puma560"}
    for name, chk in checks.items():
        assert chk["max_rel_diff"] < 1e-9, name


def test_pinocchio_side_agrees(results):
    assert results["pinocchio_builds"], "the Pinocchio C++ side was not built"
    checks = results["timing"]["checks"]
    assert any(k.startswith("bundle_pin") for k in checks)
    for name, chk in checks.items():
        if name.startswith(("bundle_pin", "terms_pin")):
            for q, err in chk.items():
                if q != "states":
                    assert err < 1e-9, (name, q)
    assert results["ratios"]["bundle_vs_pinocchio"]["value"] is not None


def test_counts_and_sizes(results):
    assert results["ops"]["puma560"]["dynamics"] > 0
    assert set(results["ops"]["ring"]) == {"2", "3"} or set(results["ops"]["ring"]) == {2, 3}
    rows = results["scaling"]
    assert [r["r"] for r in rows] == [2, 3]
    assert all(_positive(r["text_x86_O2"]) and _positive(r["generate_s"]) for r in rows)
    if shutil.which("valgrind"):
        assert _positive(results["callgrind"]["gen"]["Ir"])
    assert set(results["ratios"]) >= {"bundle_vs_pinocchio", "ops_D_E", "step2_vs_pcg_step"}


def test_step_text_is_broken_down(results):
    """The step's reachable text, named: its symbols are the step's own kernels and runtime
    (step_measure, ctrl_step among them, in their groups) and add up to no more than the text
    ``size`` reports, and to most of it: ``size`` also counts the unwinding tables and the
    alignment, a few kB of the 56 kB at r = 2, hence the 80 % floor."""
    st = results["step_text"]["ring2_puma560"]
    groups = {name: group for name, _, group in st["symbols"]}
    assert groups["puma560_step_measure"] == "per-arm kernels"
    assert groups["ring2_puma560_ctrl_step"] == "runtime"
    assert groups["object_measure"] == "object level"
    assert sum(st["parts"].values()) == sum(b for _, b, _ in st["symbols"])
    assert 0.8 * st["step"] < sum(st["parts"].values()) <= st["step"]


def test_parser_registers_bench():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    add_bench_parser(sub)
    args = parser.parse_args(["bench", "--json", "--quick"])
    assert args.json and args.quick and args.func is not None


# ---- the strongest contestants (issue 15) ---------------------------------------------------
# Pinocchio's own code generation (its templates on casadi::SX, emitted by CasADi), the control
# step composed from its kernels, and the cold step. The codegen contestant's emitted C is
# checked twice: by the harness against the generated C (the per-arm bundle, D + E, the inverse
# dynamics, and the composed step's torques against the generated step's at every state of the
# run), and here against Pinocchio's library (Python bindings) at random states. The compiled
# generator program is cached in the build cache; on a fresh machine the quick run compiles it
# once (about two minutes more).
#
# Tolerance: every comparison is of one double-precision quantity computed in another order
# (observed at most about 2e-15 relative); 1e-12 keeps a thousandfold margin over that and is
# still far below any modelling error (a wrong inertia or frame gives 1e-3 or more).

AGREE = 1e-12
"""Relative agreement of two evaluations of one quantity (see the module docstring)."""


def test_contestants_are_timed(results):
    assert "kernel_sets" in results["pcg"], results["pcg"].get("unavailable")
    t = results["timing"]["variants"]
    names = {
        "pcg_bundle",
        "gen_DE",
        "gen_D_E",
        "gen_ID",
        "pcg_DE",
        "pcg_D_E",
        "pcg_ID",
        "pcg_step_ring2_puma560",
        "cold_gen_step_ring2_puma560",
        "cold_pcg_step_ring2_puma560",
        "cold_gen_step_ring3_puma560",
        "gen_bundles_ring2_puma560",
        "cold_gen_bundles_ring2_puma560",
    }
    assert names <= set(t)
    for name in names:
        assert math.isfinite(t[name]["median_ns"]) and t[name]["median_ns"] > 0, name
    assert t["cold_gen_step_ring2_puma560"]["batch"] == 1  # one call per repetition
    # the floor variant runs less than the step it bounds (the bundles are a part of its work)
    assert t["gen_bundles_ring2_puma560"]["median_ns"] < t["gen_step_ring2_puma560"]["median_ns"]


def test_floors_follow_their_formula():
    """``floors`` on hand-made numbers: the warm bound is the generated bundles over
    Pinocchio's, and the composed step's allowed shared part (t b − a) / (1 − t) with
    a = 17332 − 13787 and b = 21178 − 13787 (the shared part 21178 − 2 × 3695.5)."""
    v = {
        "gen_bundles_ring2_puma560": 500.0,
        "pinhdr_2p_bundles_ring2_puma560": 4000.0,
        "pinlib_2p_bundles_ring2_puma560": 5000.0,
        "gen_step_ring2_puma560": 2000.0,
    }
    res = {
        "rs": [2],
        "timing": {"variants": {k: {"group": "step", "median_ns": x} for k, x in v.items()}},
        "callgrind": {
            "gen_step_ring2_puma560": {"Ir": 17332.0},
            "pcg_step_ring2_puma560": {"Ir": 21178.0},
            "pcg_bundle": {"Ir": 3695.5},
        },
        "ratios": {"step2_vs_pcg_step": {"target": 0.5}},
    }
    fl = contestants.floors(res)
    assert fl["warm"]["floor"] == 500.0 / 4000.0 and "cold" not in fl
    assert fl["pcg"]["shared_Ir"] == 13787.0
    assert abs(fl["pcg"]["allowed_Ir"] - (0.5 * 7391.0 - 3545.0) / 0.5) < 1e-9


def test_codegen_contestant_equals_the_generated_c(results):
    """The harness's checks at every state: Pinocchio-codegen's C against the generated C."""
    checks = results["timing"]["checks"]
    for name in ("bundle_pcg_bundle", "dynamics_pcg_DE", "dynamics_pcg_D_E", "dynamics_pcg_ID"):
        assert checks[name]["states"] > 0, name
        for q, err in checks[name].items():
            if q not in ("states", "against"):
                assert err < AGREE, (name, q, err)
    assert checks["dynamics_pcg_DE"]["against"] == "gen_DE"
    assert checks["dynamics_pcg_ID"]["against"] == "gen_ID"


def test_composed_step_equals_the_generated_step(results):
    """Torque for torque, from fresh controllers over the run's states; no step faulted."""
    chk = results["timing"]["checks"]["step_pcg_ring2_puma560"]
    assert chk["states"] > 0 and chk["faults"] == 0
    assert chk["tau"] < AGREE
    stats = results["timing"]["step_stats"]["ring2_puma560_pcg"]
    assert stats["steps"] > 0 and stats["faults"] == 0 and stats["damped"] == 0


def _kernels(results, tmp_path) -> ctypes.CDLL:
    """The emitted Pinocchio-codegen C of the bundle system's arm 0, as a shared library."""
    src = Path(results["pcg"]["kernels_dir"]) / "pcg_puma560.c"
    lib = tmp_path / "pcg.so"
    subprocess.run(["gcc", "-O1", "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
    return ctypes.CDLL(str(lib))


def _call(lib, name: str, inputs: list[np.ndarray], sizes: list[int]) -> list[np.ndarray]:
    """One CasADi-convention call (arg, res, iw, w, mem) of ``name`` with work from _work."""
    n_arg, n_res, n_iw, n_w = (ctypes.c_int() for _ in range(4))
    getattr(lib, f"{name}_work")(*(ctypes.byref(x) for x in (n_arg, n_res, n_iw, n_w)))
    ins = [np.ascontiguousarray(x, dtype=float) for x in inputs]
    outs = [np.zeros(k) for k in sizes]
    dp = ctypes.POINTER(ctypes.c_double)
    arg = (dp * max(n_arg.value, len(ins)))(*[x.ctypes.data_as(dp) for x in ins])
    res = (dp * max(n_res.value, len(outs)))(*[x.ctypes.data_as(dp) for x in outs])
    iw = (ctypes.c_int * (n_iw.value + 1))()
    w = (ctypes.c_double * (n_w.value + 1))()
    assert getattr(lib, name)(arg, res, iw, w, 0) == 0
    return outs


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300))


def test_codegen_contestant_equals_pinocchios_library(results, tmp_path):
    """The emitted C against Pinocchio's library on double (the oracle's model of the same arm)
    at random states: T, J, J̇θ̇ (classical, world-aligned), D, E and rnea."""
    lib = _kernels(results, tmp_path)
    system = load_system(bench.BUNDLE_SYSTEM)
    arm = system.arms[0].arm
    model = arm_model(arm, gravity=system.base_gravity(0), rotors=True)
    data, frame, n = model.createData(), model.getFrameId(HAND), arm.n
    rng = np.random.default_rng(15)
    for _ in range(20):
        q = rng.uniform(np.maximum(arm.lower, -np.pi), np.minimum(arm.upper, np.pi))
        qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        t, j, jd, d, e = _call(lib, "pcg_puma560_bundle", [q, qd], [16, 6 * n, 6, n * n, n])
        pin.forwardKinematics(model, data, q, qd, np.zeros(n))
        pin.updateFramePlacements(model, data)
        ref_j = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        assert _rel(t.reshape(4, 4, order="F"), data.oMf[frame].homogeneous) < AGREE
        assert _rel(j.reshape(6, n, order="F"), ref_j) < AGREE
        assert _rel(jd, acc.vector) < AGREE
        assert _rel(d.reshape(n, n, order="F"), m) < AGREE
        assert _rel(e, pin.nonLinearEffects(model, data, q, qd)) < AGREE
        (tau,) = _call(lib, "pcg_puma560_ID", [q, qd, qdd], [n])
        assert _rel(tau, pin.rnea(model, data, q, qd, qdd)) < AGREE


def test_report_has_every_contestant_and_target(results, tmp_path):
    """BENCHMARKS.md as --report writes it, from this run: every target's row and the sections
    of the contestants."""
    res = dict(results, seconds=results.get("seconds", 0.0))
    md, png = tmp_path / "BENCHMARKS.md", tmp_path / "benchmarks" / "cost_vs_r.png"
    report.write_report(res, md, png)
    text = md.read_text()
    for key, row in res["ratios"].items():
        assert f"| {row['label']} |" in text, key
    for needle in ("pcg_bundle", "pcg_DE", "pcg_ID", "cold pcg step", "Footprint"):
        assert needle in text, needle
    assert png.stat().st_size > 10_000
