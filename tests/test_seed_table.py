"""The issue-25 seed table (experiments.seed_table): the worst value over seeds, its margin,
the verdict and how the Markdown marks them. Hand-made run results, so every number is known."""

from __future__ import annotations

import math

import pytest

from generator.simulation.experiments.seed_table import MARGIN, markdown, row_key, summarise


def _run(seed: int, position: float, faults: float = 0.0, stable: bool = True) -> dict:
    targets = [
        {"name": "position_rms_mm", "value": position, "limit": 1.0, "passed": position <= 1.0},
        {"name": "faults", "value": faults, "limit": 0.0, "passed": faults == 0.0},
    ]
    return {"seed": seed, "stable": stable, "targets": targets}


def test_the_worst_seed_sets_the_value_and_the_margin():
    row = summarise([_run(0, 0.5), _run(1, 0.85), _run(2, 0.7)])
    t = row["targets"]["position_rms_mm"]
    assert t["worst"] == 0.85
    assert t["margin"] == pytest.approx(0.15)
    assert row["met"] and row["stable"] and row["seeds"] == [0, 1, 2]
    assert row["targets"]["faults"]["margin"] is None  # a count has no margin


def test_one_seed_missing_a_target_or_unstable_fails_the_row():
    assert not summarise([_run(0, 0.5), _run(1, 1.2)])["met"]
    assert not summarise([_run(0, 0.5), _run(1, 0.6, stable=False)])["met"]
    assert not summarise([_run(0, 0.5), _run(1, 0.6, faults=3.0)])["met"]
    nan = summarise([_run(0, math.nan)])  # a run with no value is the worst there is
    assert nan["targets"]["position_rms_mm"]["worst"] == math.inf


def test_markdown_marks_misses_and_thin_margins_and_names_the_version():
    key_ok = row_key("sys_a", "track", "pinocchio", 0.007, "synthesis")
    key_thin = row_key("sys_b", "track", "mujoco", 0.001, "rule")
    key_miss = row_key("sys_c", "track", "pinocchio", 0.007, "rule")
    assert key_ok == "sys_a|track|pinocchio|7ms|synthesis"
    table = {
        key_ok: {**summarise([_run(0, 0.5)]), "synthesis_version": 12},
        key_thin: summarise([_run(0, 1.0 - MARGIN / 2)]),
        key_miss: summarise([_run(0, 1.1)]),
    }
    text = markdown(table)
    lines = {ln.split("|")[1].strip(): ln for ln in text.splitlines() if ln.startswith("| sys_")}
    assert "synthesis (version 12)" in lines["sys_a"] and "0.5 (+50 %)" in lines["sys_a"]
    assert "*0.9 (+10 %)*" in lines["sys_b"] and lines["sys_b"].endswith("| yes |")
    assert "**1.1 (-10 %)**" in lines["sys_c"] and lines["sys_c"].endswith("| no |")
