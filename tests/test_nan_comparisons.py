"""A model that returns NaN at some states fails every comparison (issue 30).

Python's ``max(worst, e)`` drops a NaN (``max(0.0, nan)`` is 0.0), so a worst-error fold built on
it reports the error of the other states and passes. Every fold in the product goes through
``generator.model.accuracy.worse`` / ``WorstError`` instead; here each comparison the product
offers — ``multiarm demo``'s per-arm agreement, ``multiarm check`` (``check_system``) and the
compiled C against the CasADi model (``binding.agreement``, ``check --generated``) — is given a
model broken at a few states only, and must report NaN and fail.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import generator
from generator.codegen import binding
from generator.description.system import load_system
from generator.model.accuracy import WorstError, worse, worst
from generator.model.symbolic_arm import ArmModelOptions, SymbolicArm
from generator.model.symbolic_system import SymbolicSystem
from generator.reference import agreement as agreement_module
from generator.reference.check import check_system, passed, table

from helpers import GENERATED, needs_gcc

NAN = math.nan


def test_worse_puts_nan_above_everything():
    assert math.isnan(worse(0.0, NAN)) and math.isnan(worse(NAN, 0.0))
    assert math.isnan(worse(math.inf, NAN))
    assert worse(1.0, math.inf) == math.inf
    assert worse(2.0, 1.0) == 2.0
    for order in ([1.0, NAN, 3.0], [NAN, 1.0, 3.0], [1.0, 3.0, NAN]):
        assert math.isnan(worst(order)), order
    assert worst([]) == 0.0


def test_worst_error_keeps_the_case_of_the_nan():
    w = WorstError()
    w.add(1e-3, "a")
    w.add(NAN, "b")
    w.add(5.0, "c")  # a larger number after the NaN does not hide it
    assert math.isnan(w.value) and w.where == "b"
    assert not w.within(10.0)
    w = WorstError()
    w.add(1e-3, "a")
    w.add(2e-3, "b")
    assert w.value == 2e-3 and w.where == "b" and w.within(1e-2)


class _NanBias:
    """A SymbolicArm whose bias E is NaN at every ``period``-th call of the bundle."""

    def __init__(self, arm, options, period: int = 7):
        self._model = SymbolicArm(arm, options)
        self.options = self._model.options
        self.period, self.calls = period, 0

    def bundle(self, q, qd):
        out = [np.array(x) for x in self._model.bundle(q, qd)]
        self.calls += 1
        if self.calls % self.period == 0:
            out[4] = np.full_like(out[4], NAN)
        return out


def test_demo_agreement_reports_a_bias_nan_at_some_states(monkeypatch):
    monkeypatch.setattr(agreement_module, "SymbolicArm", _NanBias)
    arm = generator.load_arm("puma560")
    a = agreement_module.agreement(arm, ArmModelOptions(), samples=20, seed=0, label="nan")
    assert math.isnan(a.max_error["E"])
    assert all(math.isfinite(a.max_error[k]) for k in ("T", "J", "Jdot_qdot", "D"))
    (line,) = a.non_finite()
    assert line.startswith("  E: nan at q = [")
    assert not worst(a.max_error.values()) <= 1e-10  # demo's verdict: DISAGREES


class _NanFirstState:
    """A system model whose arm terms are NaN at the first state checked only (the old fold
    kept the later states' finite errors)."""

    def __init__(self, model: SymbolicSystem):
        self._model, self.calls = model, 0

    def __getattr__(self, name):
        return getattr(self._model, name)

    def arm_terms(self, theta, dtheta):
        out = [np.array(x) for x in self._model.arm_terms(theta, dtheta)]
        self.calls += 1
        if self.calls == 1:
            out[4] = np.full_like(out[4], NAN)
        return out


def test_check_fails_on_a_nan_at_the_first_state_only():
    system = load_system("dual_puma560_rod")
    model = _NanFirstState(SymbolicSystem(system))
    errors = check_system(system, samples=3, seed=0, model=model)
    assert model.calls == 3
    assert math.isnan(errors["E"])
    assert not passed(errors)
    assert "nan" in table(system, errors, 3) and "FAIL" in table(system, errors, 3)


class _NanOutput:
    """A compiled model whose ``arm0_bias`` reads back NaN at every other call."""

    def __init__(self, lib):
        self._lib, self.calls = lib, 0

    def __getattr__(self, name):
        attr = getattr(self._lib, name)
        if name != "arm0_bias":
            return attr

        def broken(*args):
            self.calls += 1
            out = np.array(attr(*args), dtype=float)
            return np.full_like(out, NAN) if self.calls % 2 == 0 else out

        return broken


@needs_gcc
def test_compiled_agreement_reports_a_nan_read_back():
    lib = binding.load(GENERATED / "dual_puma560_rod")
    model = SymbolicSystem(load_system("dual_puma560_rod"))
    errors = binding.agreement(_NanOutput(lib), model, samples=4, seed=1)
    (bad,) = [k for k, v in errors.items() if not v <= 1e-12]
    assert bad.startswith("arm0_bias.") and math.isnan(errors[bad])


@pytest.mark.parametrize("error", [NAN, math.inf])
def test_relative_error_of_a_non_finite_value_fails_any_tolerance(error):
    from generator.model.accuracy import relative_error

    e = relative_error(np.array([1.0, error]), np.array([1.0, 2.0]))
    assert not e <= 1e300
