"""Mutation check of the core comparisons (issue 30): break the code on purpose, see the tests fail.

Each mutant corrupts one quantity the package computes — at a few states only (NaN, the case a
``max``-based fold once let through) or everywhere by 0.1 % (a real but small error) — and names
the tests that must then fail:

=====================  =============================================  ==========================
mutant                 what is broken                                 tests that must fail
=====================  =============================================  ==========================
arm_bias_nan           ``SymbolicArm`` bias E NaN at every 4th call   test_symbolic_arm.py
arm_bias_scaled        … E × 1.001 everywhere                         test_symbolic_arm.py
inverse_dynamics_nan   ``SymbolicArm.inverse_dynamics`` NaN, 4th call test_inverse_dynamics.py
inverse_dynamics_sc…   … × 1.001 everywhere                           test_inverse_dynamics.py
binding_bias_nan       the compiled ``arm<i>_bias`` read back NaN at  test_codegen.py: the double
                       every other call                               build against CasADi and
                                                                      against Pinocchio (each)
binding_bias_scaled    … × 1.001 everywhere                           the same two
law_torque_nan         the runtime's torque read back NaN, 3rd step   test_runtime.py: binding
law_torque_scaled      … × 1.001 every step                           vs. the Python law
=====================  =============================================  ==========================

``MULTIARM_MUTANT=<name>`` makes ``conftest.py`` apply the mutant before any test runs (the
wrappers go onto the classes, so every model built afterwards is broken). ``python
tests/mutants.py`` runs every (mutant, test) pair in its own pytest process and prints the
table; it exits 1 when a mutant survives (its tests pass) and 2 when a test cannot run at all
(collection errors are not kills). CI runs it after ``make test``.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

ENV = "MULTIARM_MUTANT"
ROOT = Path(__file__).resolve().parents[1]


class _Corrupt:
    """A callable around ``fn`` whose output ``index`` (None: the only output) is NaN at every
    ``period``-th call, or multiplied by ``factor`` at every call."""

    def __init__(self, fn, index: int | None, period: int = 0, factor: float = 1.0):
        self.fn, self.index, self.period, self.factor, self.calls = fn, index, period, factor, 0

    def _bad(self, x):
        x = np.array(x, dtype=float)
        if self.period:
            return np.full_like(x, math.nan) if self.calls % self.period == 0 else x
        return x * self.factor

    def __call__(self, *args):
        self.calls += 1
        out = self.fn(*args)
        if self.index is None:
            return self._bad(out)
        out = list(out)
        out[self.index] = self._bad(out[self.index])
        return out

    def __getattr__(self, name):  # n_instructions, name_out … of the wrapped Function
        return getattr(self.fn, name)


def _wrap_init(cls, patch: Callable) -> None:
    init = cls.__init__

    def __init__(self, *args, **kwargs):
        init(self, *args, **kwargs)
        patch(self)

    cls.__init__ = __init__


def _arm_bias(**corrupt) -> None:
    from generator.model.symbolic_arm import SymbolicArm

    def patch(model):
        model.bias = _Corrupt(model.bias, None, **corrupt)
        model.bundle = _Corrupt(model.bundle, 4, **corrupt)  # (T, J, Jdot_qdot, D, E)

    _wrap_init(SymbolicArm, patch)


def _inverse_dynamics(**corrupt) -> None:
    from generator.model.symbolic_arm import SymbolicArm

    def patch(model):
        model.inverse_dynamics = _Corrupt(model.inverse_dynamics, None, **corrupt)

    _wrap_init(SymbolicArm, patch)


def _binding_bias(**corrupt) -> None:
    from generator.codegen.binding import GeneratedModel

    def patch(lib):
        for i in range(lib.r):
            name = f"arm{i}_bias"
            setattr(lib, name, _Corrupt(getattr(lib, name), None, **corrupt))

    _wrap_init(GeneratedModel, patch)


def _law_torque(**corrupt) -> None:
    from generator.codegen.runtime_binding import Controller

    step = Controller.step
    bad = _Corrupt(lambda x: x, None, **corrupt)

    def mutated(self, *args):
        out = step(self, *args)
        out["tau"] = bad(out["tau"])
        return out

    Controller.step = mutated


CODEGEN = (
    "tests/test_codegen.py::test_double_build_equals_casadi_model",
    "tests/test_codegen.py::test_double_build_per_arm_equals_pinocchio",
)
LAW = ("tests/test_runtime.py::test_binding_matches_python_model_term_by_term",)
NAN_EVERY = {"arm": 4, "binding": 2, "law": 3}
SCALED = 1.001

MUTANTS: dict[str, tuple[Callable[[], None], tuple[str, ...]]] = {
    "arm_bias_nan": (lambda: _arm_bias(period=NAN_EVERY["arm"]), ("tests/test_symbolic_arm.py",)),
    "arm_bias_scaled": (lambda: _arm_bias(factor=SCALED), ("tests/test_symbolic_arm.py",)),
    "inverse_dynamics_nan": (
        lambda: _inverse_dynamics(period=NAN_EVERY["arm"]),
        ("tests/test_inverse_dynamics.py",),
    ),
    "inverse_dynamics_scaled": (
        lambda: _inverse_dynamics(factor=SCALED),
        ("tests/test_inverse_dynamics.py",),
    ),
    "binding_bias_nan": (lambda: _binding_bias(period=NAN_EVERY["binding"]), CODEGEN),
    "binding_bias_scaled": (lambda: _binding_bias(factor=SCALED), CODEGEN),
    "law_torque_nan": (lambda: _law_torque(period=NAN_EVERY["law"]), LAW),
    "law_torque_scaled": (lambda: _law_torque(factor=SCALED), LAW),
}
"""name -> (apply, the tests each of which must fail under it)."""


def apply_from_environment() -> str | None:
    """Apply the mutant ``$MULTIARM_MUTANT`` names (conftest.py calls this); its name."""
    name = os.environ.get(ENV)
    if not name:
        return None
    if name not in MUTANTS:
        raise SystemExit(f"{ENV}={name!r}: unknown mutant; known: {', '.join(MUTANTS)}")
    MUTANTS[name][0]()
    return name


def _pytest(test: str, mutant: str | None) -> int:
    env = {k: v for k, v in os.environ.items() if k != ENV}
    if mutant:
        env[ENV] = mutant
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", test]
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True).returncode


def main() -> int:
    """Every (mutant, test) pair, then every test unmutated; the table; the exit status."""
    rows, status = [], 0
    tests = sorted({t for _, ts in MUTANTS.values() for t in ts})
    for test in tests:  # each must pass unmutated, else a failure under a mutant says nothing
        rc = _pytest(test, None)
        if rc != 0:
            rows.append(("(none)", test, f"FAILS UNMUTATED (pytest exit {rc})"))
            status = 2
    for name, (_, ts) in MUTANTS.items():
        for test in ts:
            rc = _pytest(test, name)
            verdict = {0: "SURVIVED", 1: "killed"}.get(rc, f"ERROR (pytest exit {rc})")
            rows.append((name, test, verdict))
            if rc == 0:
                status = max(status, 1)
            elif rc != 1:
                status = 2
    width = max(len(r[0]) for r in rows)
    for name, test, verdict in rows:
        print(f"{name:<{width}}  {verdict:<9}  {test}")
    survived = sum(r[2] == "SURVIVED" for r in rows)
    killed = sum(r[2] == "killed" for r in rows)
    print(f"mutants: {killed} killed, {survived} survived")
    return status


if __name__ == "__main__":
    sys.exit(main())
