"""``multiarm verdict``: the tables and the one line over simulate's metrics.json files, and its
exit status (0 only when every target of at least one run is met)."""

from __future__ import annotations

import json

from generator.cli import main


def _run(folder, name, passed, experiment="track", plant="pinocchio"):
    d = folder / "results" / "dual_puma560_rod" / name  # simulate's default folder
    d.mkdir(parents=True)
    targets = [
        {
            "name": "position_rms_mm",
            "value": 0.5,
            "limit": 1.0,
            "passed": True,
            "text": "position RMS error (mm)",
        },
        {
            "name": "internal_force_rms_N",
            "value": 0.5 if passed else 3.0,
            "limit": 1.0,
            "passed": passed,
            "text": "internal force RMS (N)",
        },
    ]
    (d / "metrics.json").write_text(
        json.dumps(
            {
                "experiment": experiment,
                "system": {"name": "dual_puma560_rod"},
                "plant": plant,
                "plant_profile": {"name": "realistic"},
                "targets": targets,
            }
        )
    )


def test_all_met_exits_0(tmp_path, capsys):
    _run(tmp_path, "track", True)
    _run(tmp_path, "track_mujoco", True, plant="mujoco")
    assert main(["verdict", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "verdict: all 4 targets of 2 runs met" in out
    assert "dual_puma560_rod · mujoco · realistic · track" in out


def test_a_missed_target_is_named_and_exits_1(tmp_path, capsys):
    _run(tmp_path, "track", True)
    _run(tmp_path, "press", False, experiment="press")
    (tmp_path / "results" / "mine").mkdir()
    (tmp_path / "results" / "mine" / "metrics.json").write_text('{"a user": "file"}')
    assert main(["verdict", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "verdict: 1 of 4 targets not met, in 1 of 2 runs" in out
    assert "not met: dual_puma560_rod · pinocchio · realistic · press: internal_force_rms_N" in out
    assert "FAIL  internal force RMS (N)" in out
    assert "skipped" in out and "mine" in out


def test_no_runs_is_not_a_pass(tmp_path, capsys):
    assert main(["verdict", str(tmp_path)]) == 1
    assert "no simulate runs found" in capsys.readouterr().out
    assert main(["verdict", str(tmp_path / "absent")]) == 2
