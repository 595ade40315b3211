"""Fixtures shared by the test modules; plain helpers (paths, skip markers, description-file
editing, poses) are in ``helpers.py``."""

from __future__ import annotations

import pytest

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
