"""The multi-arm model against Pinocchio's closed chain (constraintDynamics with 6D rigid
constraints between each hand and a free-flyer object): per-arm terms, statics (5) and
dynamics (6) with and without a contact wrench, for r = 1, 2, 3, 4, 8 and the redundant pair.
Tolerances are generator.check.TOLERANCE (1e-10 per-arm and statics, 1e-8 for (6)), justified
there."""
import dataclasses
import json

import numpy as np
import pytest

from generator.check import QUANTITIES, TOLERANCE, check_system
from generator.cli import main
from generator.scaling import ring_system
from generator.symbolic_system import SystemModelOptions
from generator.system import load_system, system_presets

GROUP = dict(QUANTITIES)


def _assert_within(errors):
    bad = {k: e for k, e in errors.items() if e > TOLERANCE[GROUP[k]]}
    assert not bad, bad
    assert len(errors) == len(QUANTITIES)


@pytest.mark.parametrize("name", system_presets())
def test_presets_match_pinocchio(name):
    _assert_within(check_system(load_system(name), samples=25, seed=1))


def test_single_arm_system_matches_pinocchio():
    dual = load_system("dual_puma560_rod")
    single = dataclasses.replace(dual, arms=dual.arms[:1], s_i=np.zeros(0, dtype=int))
    errors = check_system(single, samples=25, seed=2)
    _assert_within(errors)
    assert errors["f_r"] == 0.0          # no internal force with one arm


def test_eight_arms_match_pinocchio():
    _assert_within(check_system(ring_system(8), samples=5, seed=3))


def test_rotor_free_model_matches_rotor_free_pinocchio():
    _assert_within(check_system(load_system("dual_puma560_rod"), samples=10, seed=4,
                                options=SystemModelOptions(rotors=False)))


def test_check_command_json_and_exit_code(capsys):
    assert main(["check", "dual_puma560_rod", "--samples", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] is True
    assert set(out["max_relative_error"]) == {k for k, _ in QUANTITIES}
    assert max(out["max_relative_error"].values()) < 1e-8


def test_check_command_fails_loudly_on_a_wrong_model(capsys, monkeypatch):
    """The check must be able to fail: perturb the object's mass in the model only."""
    import generator.check as check
    real = check.SymbolicSystem

    def wrong(system, options):
        heavier = dataclasses.replace(system, object=dataclasses.replace(
            system.object, mass=system.object.mass * 1.01))
        return real(heavier, options)
    monkeypatch.setattr(check, "SymbolicSystem", wrong)
    assert main(["check", "dual_puma560_rod", "--samples", "2"]) == 1
    assert "FAIL" in capsys.readouterr().out
