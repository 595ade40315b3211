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
