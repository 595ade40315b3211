"""The C control runtime (runtime_c/, issue 5).

* the CMake project builds (strict flags, reference vectors from the Python model) and its
  ctest suite passes: the law term by term, every safety behaviour, parameter validation, the
  fuzz driver (100 000 steps), the rt_loop smoke run;
* the Python binding (generator.codegen.runtime_binding) agrees with the Python-model reference of
  each
  term (runtime_c/tests/make_vectors.py) and shows the safety behaviour;
* an ASan + UBSan build (Debug, to keep it quick) runs the safety tests and the fuzz driver
  clean.
.ci/runtime_checks.sh runs the longer checks (float build, 10^6 fuzz steps, libFuzzer,
Cortex-M cross-compiles, the 7 ms loop).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from generator.model.accuracy import worse
from generator.resources import runtime_sources

from helpers import ROOT, STRICT_C, needs_cmake, needs_gcc

RUNTIME = ROOT / "runtime_c"
GENERATED = ROOT / "generated" / "dual_puma560_rod"


def _vectors_module():
    spec = importlib.util.spec_from_file_location(
        "make_vectors", RUNTIME / "tests" / "make_vectors.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def mv():
    return _vectors_module()


@pytest.fixture(scope="module")
def model(mv):
    return mv.load_model(GENERATED)[0]


def _run(cmd, cwd=None, timeout=300):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _configure_build(build: Path, *args: str, targets: tuple[str, ...] = ()) -> None:
    _run(
        [
            "cmake",
            "-S",
            str(RUNTIME),
            "-B",
            str(build),
            f"-DMULTIARM_GENERATED_DIR={GENERATED}",
            f"-DMULTIARM_PYTHON={sys.executable}",
            "-DMULTIARM_REQUIRE_VECTORS=ON",
            *args,
        ]
    )
    cmd = ["cmake", "--build", str(build), "-j", str(os.cpu_count() or 2)]
    for t in targets:
        cmd += ["--target", t]
    _run(cmd)


def _ctest_summary(text: str) -> tuple[int, int]:
    m = re.search(r"(\d+)% tests passed, (\d+) tests? failed out of (\d+)", text)
    assert m, f"no ctest summary in:\n{text}"
    return int(m.group(2)), int(m.group(3))


@needs_cmake
def test_cmake_build_and_ctest(tmp_path):
    build = tmp_path / "build"
    _configure_build(build)
    proc = subprocess.run(
        ["ctest", "--output-on-failure"], cwd=build, capture_output=True, text=True, timeout=300
    )
    failed, total = _ctest_summary(proc.stdout)
    assert failed == 0 and proc.returncode == 0, proc.stdout + proc.stderr
    names = set(re.findall(r"Test\s+#\d+: (\S+)", proc.stdout))
    assert {
        "test_law",
        "test_safety",
        "test_params",
        "test_sensor",
        "fuzz_step",
        "rt_loop_smoke",
    } <= names
    assert total >= 6
    law = _run([str(build / "test_law")])
    worst = float(re.search(r"worst relative error (\S+)", law).group(1))
    assert worst < 1e-8
    fuzz = _run([str(build / "fuzz_step"), "100000", "3"])
    assert "100000 steps" in fuzz and "0 violations" in fuzz


@needs_cmake
def test_sanitizer_build_safety_and_fuzz(tmp_path):
    build = tmp_path / "asan"
    _configure_build(
        build,
        "-DMULTIARM_SANITIZE=ON",
        "-DCMAKE_BUILD_TYPE=Debug",
        targets=("fuzz_step", "test_safety", "test_params", "test_sensor"),
    )
    env = dict(
        os.environ,
        ASAN_OPTIONS="detect_leaks=1:abort_on_error=1",
        UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
    )
    for exe, args in (
        ("test_safety", []),
        ("test_params", []),
        ("test_sensor", []),
        ("fuzz_step", ["100000", "9"]),
    ):
        proc = subprocess.run(
            [str(build / exe), *args], capture_output=True, text=True, env=env, timeout=300
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr, proc.stderr
    assert "0 violations" in proc.stdout


# ---- the Python binding ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def controller():
    from generator.codegen.runtime_binding import Controller

    return Controller(GENERATED)


def _load_case(ctrl, case):
    ctrl.init()
    ctrl.set_params(
        **{
            k: case[k]
            for k in (
                "kp",
                "kd",
                "kf",
                "ki",
                "kv",
                "s_e",
                "R_e",
                "dt",
                "tau_max",
                "integral_max",
                "manipulability_min",
                "damping",
            )
        }
    )
    ctrl.s_i = case["s_i"][: ctrl.s_i.size]
    ctrl.check()
    ctrl.integral = case["integral0"]


def _rel(got, ref):
    ref = np.asarray(ref, dtype=float)
    return float(np.max(np.abs(np.asarray(got) - ref)) / max(np.max(np.abs(ref)), 1.0))


@needs_gcc
def test_binding_matches_python_model_term_by_term(controller, model, mv):
    terms = ("z_c", "R_a", "u_c", "h_c", "manipulability", "tau_pm", "tau_f", "tau")
    for case in mv.cases(model, seed=11):
        ref = mv.reference(model, case)
        _load_case(controller, case)
        out = controller.step(
            case["theta"],
            case["dtheta"],
            case["f_h"],
            case["z_d"],
            case["u_d"],
            case["du_d"],
            case["h_d"],
        )
        assert out["rc"] == 0 and out["fault"] == 0, (case["name"], out)
        for k in terms:
            assert _rel(out[k], ref[k]) < 1e-9, (case["name"], k, _rel(out[k], ref[k]))
        assert _rel(controller.integral, ref["integral"]) < 1e-9, case["name"]
        mask = 1 | 2 | 4
        assert out["status"] & mask == ref["status"], (case["name"], out["flags"])


@needs_gcc
def test_binding_safety_and_validation(controller, model):
    from generator.codegen import runtime_binding as rb

    th = model.system.home
    z = np.array(model.z(th)[0]).ravel()
    nu, n = controller.nu, controller.n
    zeros = np.zeros(nu)
    controller.init()
    out = controller.step(th, np.zeros(n), zeros, z, zeros, zeros, zeros)
    assert out["rc"] == rb.OK and out["flags"] == []
    hold = out["tau_pm"]
    # a NaN wrist wrench: sensor fault, gravity hold, latched until reset
    bad = zeros.copy()
    bad[2] = np.nan
    out = controller.step(th, np.zeros(n), bad, z, zeros, zeros, zeros)
    assert out["rc"] == rb.FAULT and out["fault"] == rb.FAULT_SENSOR and "HOLD" in out["flags"]
    assert np.allclose(out["tau"], hold, rtol=1e-9, atol=1e-9)
    out = controller.step(th, np.zeros(n), zeros, z, zeros, zeros, zeros)
    assert out["rc"] == rb.FAULT and controller.fault == rb.FAULT_SENSOR
    # an infinite joint angle: zero torque
    th_bad = th.copy()
    th_bad[0] = np.inf
    out = controller.step(th_bad, np.zeros(n), zeros, z, zeros, zeros, zeros)
    assert "ZERO" in out["flags"] and np.all(out["tau"] == 0)
    controller.reset()
    assert controller.fault == rb.FAULT_NONE
    assert controller.step(th, np.zeros(n), zeros, z, zeros, zeros, zeros)["rc"] == rb.OK
    # validation codes through the binding
    for field, value, code in (
        ("kp", -1.0, rb.ERR_GAIN),
        ("dt", 0.0, rb.ERR_PERIOD),
        ("tau_max", 0.0, rb.ERR_LIMIT),
        ("damping", 0.0, rb.ERR_SINGULAR),
    ):
        controller.init()
        setattr(controller, field, value)
        assert controller.validate() == code, field
        with pytest.raises(ValueError):
            controller.check()
    controller.init()
    controller.s_e[0] = 2
    assert controller.validate() == rb.ERR_SELECTION
    controller.init()
    controller.R_e[:, 0] *= 1.1
    assert controller.validate() == rb.ERR_FRAME
    controller.init()
    assert controller.validate() == rb.OK
    with pytest.raises(ValueError):
        controller.step(th[:3], np.zeros(n), zeros, z, zeros, zeros, zeros)


@needs_gcc
def test_binding_velocity_lag_is_the_delayed_reference(controller, model):
    """``u_lag`` (C API 12) through the binding: the torques with u_lag = 8.5 ms are those of
    u_lag = 0 fed the delayed reference u_d − u_lag u̇_d (1e-12 relative: one product and one
    difference rounded apart), they differ from the undelayed reference's, and a lag beyond
    MA_U_LAG_MAX_STEPS (16) periods is refused (ERR_PERIOD)."""
    from generator.codegen import runtime_binding as rb

    th, dth, z, zeros = _at_rest(controller, model)
    u_d, du_d = zeros.copy(), zeros.copy()
    u_d[:6] = [0.02, -0.01, 0.03, 0.05, -0.02, 0.01]
    du_d[:6] = [0.3, 0.2, -0.1, 0.4, -0.3, 0.2]
    lag = 0.0085
    controller.init()
    assert controller.u_lag == 0.0
    controller.u_lag = lag
    controller.check()
    on = controller.step(th, dth, zeros, z, u_d, du_d, zeros)
    controller.init()
    delayed = controller.step(th, dth, zeros, z, u_d - lag * du_d, du_d, zeros)
    controller.init()
    off = controller.step(th, dth, zeros, z, u_d, du_d, zeros)
    assert on["rc"] == delayed["rc"] == off["rc"] == rb.OK
    for k in ("tau_pm", "tau_f"):
        assert _rel(on[k], delayed[k]) < 1e-12, k
    assert np.max(np.abs(on["tau_pm"] - off["tau_pm"])) > 1e-3
    controller.init()
    controller.u_lag = 17 * controller.dt
    assert controller.validate() == rb.ERR_PERIOD
    controller.u_lag = 16 * controller.dt
    assert controller.validate() == rb.OK


@needs_gcc
def test_runtime_refuses_another_generated_api_version(tmp_path):
    """The runtime compiles against the committed folder, and not against one whose header
    announces another <PREFIX>_API_VERSION (a folder generated by another multiarm)."""

    def compile_with(folder: Path):
        return subprocess.run(
            [
                "gcc",
                *STRICT_C,
                "-fsyntax-only",
                f"-I{folder}",
                f"-I{RUNTIME / 'include'}",
                "-DMULTIARM_PREFIX=dual_puma560_rod",
                "-DMULTIARM_PREFIX_UPPER=DUAL_PUMA560_ROD",
                '-DMULTIARM_MODEL_HEADER="dual_puma560_rod.h"',
                *[str(s) for s in runtime_sources(RUNTIME)],
            ],
            capture_output=True,
            text=True,
        )

    assert compile_with(GENERATED).returncode == 0
    old = tmp_path / "old"
    shutil.copytree(GENERATED, old)
    header = old / "dual_puma560_rod.h"
    text = header.read_text()
    assert re.search(r"#define DUAL_PUMA560_ROD_API_VERSION \d+", text)
    header.write_text(
        re.sub(
            r"#define DUAL_PUMA560_ROD_API_VERSION \d+",
            "#define DUAL_PUMA560_ROD_API_VERSION 1",
            text,
        )
    )
    out = compile_with(old)
    assert out.returncode != 0 and "API_VERSION" in out.stderr


# ---- the wrist-wrench chain: bias, low-pass filter, tare; the default torque limits ------------


def _at_rest(controller, model):
    th = model.system.home
    z = np.array(model.z(th)[0]).ravel()
    return th, np.zeros(controller.n), z, np.zeros(controller.nu)


@needs_gcc
def test_binding_default_tau_max_is_the_preset_effort(controller):
    from generator.description.arm import load_arm

    controller.init()
    effort = load_arm("puma560").effort
    assert np.all(np.isfinite(effort))
    np.testing.assert_allclose(controller.tau_max, np.tile(effort, 2), rtol=1e-12)
    np.testing.assert_allclose(effort, [97.6, 186.4, 89.4, 24.2, 20.1, 21.3])


@needs_gcc
def test_binding_filter_step_response_is_the_documented_difference_equation(controller, model):
    from generator.codegen import runtime_binding as rb

    th, dth, z, zeros = _at_rest(controller, model)
    controller.init()
    fc, dt = 8.0, 0.007
    controller.f_h_cutoff = fc
    controller.dt = dt
    assert controller.commit() == rb.OK
    a = 1.0 - np.exp(-2.0 * np.pi * fc * dt)
    rng = np.random.default_rng(4)
    x = rng.normal(0.0, 5.0, (40, controller.nu))
    x[5:] += 20.0  # a step on top of noise
    y = x[0].copy()
    for k in range(40):
        out = controller.step(th, dth, x[k], z, zeros, zeros, zeros)
        assert out["rc"] == rb.OK
        if k > 0:
            y = y + a * (x[k] - y)
        np.testing.assert_allclose(out["f_h"], y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(controller.f_h_filtered, y, rtol=0, atol=1e-12)
    # h_c is the sensor map of the filtered wrench, not of the raw one
    ref = controller.model
    h = np.array(ref.sensor(th, dth, y, zeros[:6])[0]).ravel()
    np.testing.assert_allclose(out["h_c"], h, rtol=1e-9, atol=1e-9)
    # reset: the next sample initialises the filter (no start-up transient)
    controller.reset()
    assert controller.filter_primed == 0
    out = controller.step(th, dth, x[0], z, zeros, zeros, zeros)
    np.testing.assert_array_equal(out["f_h"], x[0])
    # validation: negative, non-finite, above 1 / (2 dt)
    for bad in (-1.0, np.nan, np.inf, 0.51 / dt):
        controller.init()
        controller.f_h_cutoff[3] = bad
        assert controller.validate() == rb.ERR_FILTER, bad
        with pytest.raises(ValueError, match="ERR_FILTER"):
            controller.check()


@needs_gcc
def test_binding_tare_removes_the_sensor_bias(controller, model):
    from generator.codegen import runtime_binding as rb

    th, dth, z, zeros = _at_rest(controller, model)
    nu = controller.nu
    rng = np.random.default_rng(7)
    controller.init()
    bias = np.tile([1.0, -0.6, 0.8, 0.1, -0.05, 0.08], controller.r)
    truth = rng.normal(0.0, 3.0, nu)  # what an unbiased sensor reads
    # before the tare: the bias is in the measurement
    out_true = controller.step(th, dth, truth, z, zeros, zeros, zeros)
    controller.reset()
    out_biased = controller.step(th, dth, truth + bias, z, zeros, zeros, zeros)
    assert np.max(np.abs(out_biased["h_c"] - out_true["h_c"])) > 0.1
    # tare at the known state: 200 noisy samples of raw = expected + bias + noise
    expected = truth
    samples = expected + bias + rng.normal(0.0, 0.5, (200, nu))
    assert controller.tare_begin() == rb.OK
    for row in samples:
        assert controller.tare_add(row, expected) == rb.OK
    assert controller.tare_count == 200
    assert controller.tare_end() == rb.OK
    np.testing.assert_allclose(
        controller.f_h_bias, (samples - expected).mean(axis=0), rtol=0, atol=1e-12
    )
    assert np.max(np.abs(controller.f_h_bias - bias)) < 4 * 0.5 / np.sqrt(200) + 1e-12
    # after the tare: the raw (biased) reading gives the unbiased measurement
    controller.reset()
    out = controller.step(th, dth, truth + controller.f_h_bias, z, zeros, zeros, zeros)
    np.testing.assert_allclose(out["f_h"], truth, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["h_c"], out_true["h_c"], rtol=1e-9, atol=1e-9)
    # the one-call form, expected None = 0 (before grasping)
    assert controller.tare(np.tile(bias, (5, 1))) == rb.OK
    np.testing.assert_allclose(controller.f_h_bias, bias, rtol=0, atol=1e-12)
    # errors: no samples, a bad sample (not counted), no tare begun, a mean beyond f_max
    assert controller.tare_begin() == rb.OK and controller.tare_end() == rb.ERR_TARE
    assert controller.tare_add(bias) == rb.ERR_TARE  # no tare in progress
    controller.tare_begin()
    bad = bias.copy()
    bad[0] = np.nan
    assert controller.tare_add(bad) == rb.ERR_TARE and controller.tare_count == 0
    assert (
        controller.tare_add(np.full(nu, controller.f_max), np.full(nu, -controller.f_max)) == rb.OK
    )
    assert controller.tare_end() == rb.ERR_BIAS
    np.testing.assert_allclose(controller.f_h_bias, bias, rtol=0, atol=1e-12)  # unchanged
    # bias validation
    for value in (np.nan, np.inf, 1.01 * controller.f_max):
        controller.init()
        controller.f_h_bias[2] = value
        assert controller.validate() == rb.ERR_BIAS, value


def test_disturbance_observer_matches_pinocchio():
    """The runtime's observer estimate, step by step, against the same recursion evaluated with
    Pinocchio's own algorithms (crba for D, nonLinearEffects for E, the frame Jacobian and
    placement of the hand): tau_d,k = tau_d,k-1 + b (raw_k - tau_d,k-1), raw_k = D a + E +
    J^T f - mean(tau sent dob_delay + 1 and + 2 steps ago), f the previous step's wrench in base
    axes, a the difference of the velocities. Tolerance 1e-9 N m: both sides are double
    evaluations of the same mechanics by independent algorithms (round-off ~1e-13 of torques
    of ~100 N m), and the recursion only sums them."""
    from generator.codegen.runtime_binding import Controller
    from generator.description.system import load_system
    from generator.reference import ArmReference

    system = load_system("dual_puma560_rod")
    ctrl = Controller(GENERATED)
    ctrl.dob_cutoff = 20.0
    ctrl.dob_delay = 1
    ctrl.dob_max = np.full(system.n, 1e3)
    ctrl.check()
    refs = [ArmReference(m.arm, system.base_gravity(i)) for i, m in enumerate(system.arms)]
    rng = np.random.default_rng(5)
    theta = system.home + rng.normal(scale=0.02, size=system.n)
    b = -np.expm1(-2 * np.pi * 20.0 * ctrl.dt)
    nu = 6 * system.r
    est, sent, qd_prev, f_prev = np.zeros(system.n), [], None, None
    worst = 0.0
    for k in range(10):
        dtheta = rng.normal(scale=0.05, size=system.n)
        f_h = rng.normal(scale=5.0, size=nu)
        z0 = np.zeros(nu)
        out = ctrl.step(theta, dtheta, f_h, z0, z0, z0, z0)
        assert out["rc"] == 0
        if k >= ctrl.dob_delay + 2:
            a = (dtheta - qd_prev) / ctrl.dt
            tau_app = 0.5 * (sent[-1 - ctrl.dob_delay] + sent[-2 - ctrl.dob_delay])
            raw = np.zeros(system.n)
            for i, (sl, ref) in enumerate(zip(system.slices, refs, strict=True)):
                R = ref.fk(theta[sl])[:3, :3]
                w = f_prev[6 * i : 6 * i + 6]
                wb = np.r_[R @ w[:3], R @ w[3:]]
                raw[sl] = (
                    ref.mass_matrix(theta[sl]) @ a[sl]
                    + ref.bias(theta[sl], dtheta[sl])
                    + ref.jacobian(theta[sl]).T @ wb
                    - tau_app[sl]
                )
            est = est + b * (raw - est)
            worst = worse(worst, float(np.abs(out["tau_d"] - est).max()))
        else:
            assert np.all(out["tau_d"] == 0.0)
        sent.append(out["tau"].copy())
        qd_prev, f_prev = dtheta, f_h - np.asarray(ctrl.f_h_bias)
    assert worst < 1e-9, worst
