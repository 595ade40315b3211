"""The attribution of the realistic cell's internal wrench (docs/puma_cell.md,
generator/simulation/attribution.py): one change per case, and its central claim at rest."""

from __future__ import annotations

import dataclasses

from generator.description.system import load_system
from generator.simulation.control.gain_rule import derive
from generator.simulation.experiments import attribution as at
from generator.simulation.plant.profile import PlantProfile

SYSTEM = load_system("dual_puma560_rod")


def _changed(a, b) -> set[str]:
    return {f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)}


def test_every_case_changes_one_thing():
    realistic = PlantProfile.realistic()
    gains = derive(SYSTEM, "track", realistic).gains
    names = set()
    for case in at.CASES:
        plant = _changed(case.plant_change(realistic), realistic)
        law = _changed(case.gains_change(gains), gains) - {"note"}
        names.add((case.group, case.name))
        # at most one profile field (one effect of the plant) and the controller part named
        assert len(plant) <= 1, (case.name, plant)
        assert law <= {"dob_hz", "kd"}, (case.name, law)
        if case.group == "plant, one effect off":
            assert len(plant) == 1 and not law, case.name
    assert len(names) == len(at.CASES)  # no two rows alike


def test_friction_and_its_observer_make_the_internal_force_at_rest():
    # The rows "at rest: shipped" (2.36 N over 2.5 s) and "observer off, friction × 0"
    # (0.474 N: the wrist noise's floor, force_loop predicts 0.45 N): a 5x ratio. Over the
    # 1 s window of this shorter run the ratio must still exceed 3 (the floor alone is within
    # 10 % of its 2.5 s value; 3 leaves room for the shorter average of the shipped bursts).
    shipped, floor = (
        at.run_case(SYSTEM, c, duration=1.5)
        for c in at.CASES
        if c.group == "at rest" and c.name in ("shipped", "observer off, friction × 0")
    )
    for m in (shipped, floor):
        assert m["faults"] == 0 and m["saturated_steps"] == 0, m
    assert shipped["internal_force_rms_N"] > 3.0 * floor["internal_force_rms_N"], (shipped, floor)
    assert floor["internal_force_rms_N"] < 0.6, floor
