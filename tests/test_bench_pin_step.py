"""The law on Pinocchio's C++ API, the contestant ``pin_step`` of ``multiarm bench`` (issue 29),
gives the generated step's torques.

Built here as the bench builds it (``run.prepare_pin_steps``, ``run.build_harness`` with
``PINSTEP``: ``benchmarks/pin_step.cpp``, one Pinocchio translation unit of about a minute and
a half, cached in ``<build cache>/bench_pin_step``), on the dual PUMA (``dual_puma560_rod``):

- whole steps: the harness runs the runtime's ``ctrl_step`` on the generated folder and on its
  twin ``dual_puma560_rod_pin`` (measure and control's per-arm part by Pinocchio, the object
  level the folder's own) from fresh controllers over the same five random closed-chain states
  and compares the torques;
- per arm, with the damped inverse too (the bench's states never take the damped path):
  ``pinstep_arm_measure`` / ``pinstep_arm_torque`` of ``libbench_pinstep.so`` against the
  generated ``arm<k>_measure``, ``arm<k>_torque`` and ``arm<k>_torque_dls`` at random joint
  states and object-level inputs.

Tolerance 1e-12 relative to the largest entry: both sides are the same law in double
precision, evaluated in different orders (Pinocchio's recursions and an LU of J_i against the
generated straight-line expressions and two 3 x 3 solves at the wrist centre), so they differ
by rounding amplified by the conditioning of J_i (cond(J_h) about 9 on the bench's states, see
``on_target``): about 1e-15 measured. A wrong frame, sign or missing term of the law is an
error of order 1 in some entry, far above it.
"""

from __future__ import annotations

import ctypes
import json
import subprocess

import numpy as np
import pytest

from generator.bench import run as bench
from generator.codegen import binding
from generator.codegen.emit import generate_system
from generator.description.system import load_system
from generator.resources import build_cache

from helpers import needs

pytestmark = [
    needs("make", "gcc", "g++", reason="the benchmark harness needs make, gcc and g++"),
    pytest.mark.slow,  # a Pinocchio C++ translation unit: a minute and a half once, then cached
]

SYSTEM = "dual_puma560_rod"
TOLERANCE = 1e-12
"""Relative torque difference allowed (see the module docstring)."""


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.fixture(scope="module")
def built():
    if bench.pin_prefix() is None or bench.eigen_include() is None:
        pytest.fail("Pinocchio's headers or Eigen are missing (both come with the dependencies)")
    build = (build_cache() / "bench_pin_step").resolve()
    system = load_system(SYSTEM)
    data = build / "data"
    data.mkdir(parents=True, exist_ok=True)
    (data / f"{SYSTEM}.sys").write_text(bench.system_model_text(system))
    (data / f"{SYSTEM}.states").write_text(bench.system_states_text(system, 5, seed=3))
    for f, text in generate_system(system, None).files.items():
        bench._write_if_changed(build / "gen" / SYSTEM / f, text)
    twins = bench.prepare_pin_steps(build, [(SYSTEM, system)], quiet=True)
    assert twins == [f"{SYSTEM}_pin"]
    harness = bench.build_harness(
        build, [SYSTEM, *twins], (), "pinstep_test", jobs=1, quiet=True, pin_steps=twins
    )
    return {"build": build, "harness": harness, "system": system}


def test_the_pinocchio_step_gives_the_generated_steps_torques(built):
    proc = subprocess.run(
        [str(built["harness"]), "--data", str(built["build"] / "data"), "--step", SYSTEM]
        + ["--groups", "step", "--reps", "1", "--batch", "1"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    check = res["checks"][f"step_pin_{SYSTEM}"]
    assert check["states"] == 5 and check["faults"] == 0
    assert check["tau"] <= TOLERANCE
    stats = res["step_stats"][f"{SYSTEM}_pin"]
    assert stats["steps"] > 0 and stats["faults"] == 0 and stats["damped"] == 0
    assert f"pin_step_{SYSTEM}" in res["variants"]


def test_each_arm_matches_the_generated_split_step_exact_and_damped(built):
    lib = ctypes.CDLL(str(built["build"] / "libbench_pinstep.so"))
    lib.pinstep_load.restype = ctypes.c_void_p
    lib.pinstep_load.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_int]
    ptr = ctypes.POINTER(ctypes.c_double)
    lib.pinstep_arm_measure.argtypes = [ctypes.c_void_p, ctypes.c_int] + [ptr] * 9
    lib.pinstep_arm_torque.argtypes = [ctypes.c_void_p, ctypes.c_int] + [ptr] * 8
    err = ctypes.create_string_buffer(256)
    ctx = lib.pinstep_load(str(built["build"] / "data" / f"{SYSTEM}.sys").encode(), err, 256)
    assert ctx, err.value
    gen = binding.load(built["build"] / "gen" / SYSTEM)

    def p(a):
        return a.ctypes.data_as(ptr)

    rng = np.random.default_rng(11)
    for k, mount in enumerate(built["system"].arms):
        lo, hi = np.maximum(mount.arm.lower, -np.pi), np.minimum(mount.arm.upper, np.pi)
        for _ in range(4):
            q, qd = rng.uniform(lo, hi), rng.uniform(-2, 2, 6)
            f_h = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-2, 2, 3)])
            w_p, y_f, m_x, n_r = (rng.uniform(-3, 3, 6) for _ in range(4))
            ours = [np.zeros(n) for n in (3, 9, 6, 6, 1, 87)]
            lib.pinstep_arm_measure(ctx, k, p(q), p(qd), p(f_h), *map(p, ours))
            theirs = gen.call_raw(f"arm{k}_measure", [q, qd, f_h], [True] * 6)
            for name, a, b in zip(("p_b", "R_b", "s_b", "f_b", "w"), ours, theirs, strict=False):
                assert _rel(a, b) <= TOLERANCE, (k, name)
            args = [w_p, y_f, m_x, n_r]
            for damping in (None, np.array([0.05])):
                tau_pm, tau_f = np.zeros(6), np.zeros(6)
                lib.pinstep_arm_torque(
                    ctx,
                    k,
                    p(ours[5]),
                    *map(p, args),
                    None if damping is None else p(damping),
                    p(tau_pm),
                    p(tau_f),
                )
                fn = f"arm{k}_torque" + ("" if damping is None else "_dls")
                extra = [] if damping is None else [damping]
                ref = gen.call_raw(fn, [theirs[5], None, *args, *extra], [True, True])
                assert _rel(tau_pm, ref[0]) <= TOLERANCE, (k, fn, "tau_pm")
                assert _rel(tau_f, ref[1]) <= TOLERANCE, (k, fn, "tau_f")
