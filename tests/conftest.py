"""Fixtures shared by the test modules; plain helpers (paths, skip markers, description-file
editing, poses) are in ``helpers.py``."""

from __future__ import annotations

import os

# One BLAS thread per test process: the tests run beside each other and beside the
# simulations' workers, and a second OpenBLAS thread spinning on a busy core made a 170 x 170
# eigenvalue problem 20 times slower (0.86 s against 0.04 s, measured on this machine).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest  # noqa: E402

from generator.description.arm import load_arm


@pytest.fixture(scope="session")
def puma():
    """The PUMA 560 preset arm (a frozen description, shared: do not modify its arrays)."""
    return load_arm("puma560")


@pytest.fixture(scope="session")
def panda():
    """The Franka Panda preset arm (a frozen description, shared: do not modify its arrays)."""
    return load_arm("panda")


def pytest_configure(config):
    """Apply the mutant ``$MULTIARM_MUTANT`` names, if any (``tests/mutants.py``: the mutation
    check of the core comparisons); without it nothing changes."""
    from mutants import apply_from_environment

    apply_from_environment()


# The quick tier (make test, about 5 minutes on two cores) and the rest (make test-slow; make
# test-all and CI run both): a module here is slow as a whole, for the reason given; the
# model's, generated C's and runtime's checks against Pinocchio and the bad-input corpus stay
# quick. Measured with pytest's --junitxml on two busy cores: the quick tier is a fifth of the
# whole suite's test time.
SLOW_MODULES = {
    "test_attribution": "closed-loop runs, one change at a time",
    "test_bench_pin_step": "the benchmark's step on Pinocchio's C++ API: a Pinocchio C++ build",
    "test_bench_smoke": "the benchmark's Pinocchio C++ build",
    "test_boundaries": "full-length runs at and past the loop model's boundaries",
    "test_calibration_loop": "friction calibrations in the realistic cell",
    "test_embed": "CMake builds of the emitted example",
    "test_end_to_end": "URDF pairs closed, generated, built and simulated at 7 and 1 ms",
    "test_experiments": "closed-loop runs of the experiments",
    "test_friction_identification": "friction calibrations on both plants",
    "test_hardware": "closed-loop runs of each hardware option",
    "test_install": "the wheel built and installed into fresh venvs",
    "test_notebooks": "the four notebooks executed",
    "test_on_target": "Cortex-M firmware run in QEMU",
    "test_plant_realism": "closed-loop runs on the realistic plant",
    "test_readme": "the README's console blocks run",
    "test_realistic_loop": "closed-loop runs on the realistic plant",
    "test_redundant": "closed-loop runs of the redundant arms",
    "test_robustness": "robustness sweeps",
    "test_simulate_system": "multiarm simulate on every preset",
    "test_synthesis": "the gain synthesis of every preset, and its runs",
    "test_tracking_runs": "a closed-loop run of a URDF pair against the predicted RMS",
    "test_view": "a run's animation",
}
SLOW_TESTS = {
    "test_bad_inputs.py::test_simulate_does_not_write_over_a_users_csv": "a simulate run",
    "test_bad_inputs.py::test_simulate_keeps_each_systems_results_apart": "simulate runs",
    "test_bad_inputs.py::test_simulate_out_of_space_names_the_file_and_keeps_the_old_one": (
        "a simulate run"
    ),
    "test_codegen.py::test_compile_script": ".ci/compile_generated.sh: every compiler and flag",
    "test_joint_torque_sensing.py::test_sensing_beats_none_on_the_unknown_friction": (
        "two short closed-loop runs"
    ),
    "test_video.py::test_simulate_writes_the_run_as_an_mp4": "a simulate run",
    "test_video.py::test_simulate_renders_a_gif_from_mujoco_with_the_mujoco_plant": (
        "a simulate run"
    ),
}


def pytest_collection_modifyitems(config, items):
    """Mark the slow tier (SLOW_MODULES, SLOW_TESTS) ``slow``."""
    for item in items:
        module = item.path.stem
        name = f"{item.path.name}::{item.originalname}"
        if module in SLOW_MODULES or name in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
