"""The gain synthesis (control.synthesis) and its store (control.gain_tables).

The synthesis claims two things of the gains it returns: every joint channel of the whole
cell meets GM ≥ 6 dB and PM ≥ 45° (read again here on the fine grid, channel by channel), and
its position bandwidth is the largest of its grid that does (one grid step up, a channel
falls short). The search runs here on one observer cutoff and one wrist filter (the grid's
other points repeat the same search); tests/test_cell_margins.py checks the margins
themselves against eigenvalues and direct solves."""

from __future__ import annotations

import dataclasses
import json

import pytest

from generator.description.system import load_system
from generator.simulation.control import cell_margins as cmg
from generator.simulation.control import gain_tables, synthesis
from generator.simulation.control import loop_model as lm
from generator.simulation.control.cell_model import cell_loop
from generator.simulation.control.gain_rule import derive
from generator.simulation.plant.profile import PlantProfile


@pytest.fixture
def one_point(monkeypatch):
    monkeypatch.setattr(synthesis, "DOB_HZ", (1.0,))
    monkeypatch.setattr(synthesis, "WRIST_HZ", (10.0,))


def _start(system, profile, experiment="track"):
    return derive(system, experiment, profile, checked=False).gains


def _joint_margins(system, gains, profile):
    op = lm.Operating.of_profile(profile)
    return cmg.channel_margins(cell_loop(system, gains, op))


def _internal_law_margins(system, gains, profile):
    op = lm.Operating.of_profile(profile)
    law = cmg.channel_margins(cell_loop(system, gains, op), basis="law")
    return {k: v for k, v in law.items() if k.split()[0] == "internal"}


def _short(ms) -> bool:
    return any(
        m.gm_db < synthesis.GM_MIN_DB or m.pm_deg < synthesis.PM_MIN_DEG for m in ms.values()
    )


@pytest.mark.parametrize("name", ["dual_puma560_rod", "triple_puma560_plate"])
def test_synthesis_meets_its_margins_and_no_more(one_point, name):
    """Every joint channel and every internal channel of the law meets the floors (read again
    here, channel by channel), and the position search's ω_n is the largest of its grid that
    does: one step up, the internal terms off as the search has them, some channel falls
    short."""
    system, profile = load_system(name), PlantProfile.realistic()
    res = synthesis.synthesise(system, "track", profile, 0.007, _start(system, profile))
    assert res.met, res.failing
    ms = _joint_margins(system, res.gains, profile)
    assert len(ms) == sum(m.arm.n for m in system.arms)
    internal = _internal_law_margins(system, res.gains, profile)
    assert len(internal) == (6 if system.r == 2 else 6 * system.r)  # per hand; for two, once
    for label, m in {**ms, **internal}.items():
        assert m.radius < 1.0
        assert m.gm_db >= synthesis.GM_MIN_DB - 1e-6, label
        assert m.pm_deg >= synthesis.PM_MIN_DEG - 1e-6, label
    wn = res.search[0]["wn"]
    k = synthesis.POSITION_WN.index(wn)
    if k + 1 < len(synthesis.POSITION_WN):
        off = synthesis._internal(res.gains, 0.0)
        up = synthesis._position(off, synthesis.POSITION_WN[k + 1])
        worse = {
            **_joint_margins(system, up, profile),
            **_internal_law_margins(system, up, profile),
        }
        assert _short(worse)
        assert not _short(
            {
                **_joint_margins(system, synthesis._position(off, wn), profile),
                **_internal_law_margins(system, synthesis._position(off, wn), profile),
            }
        )


def test_synthesis_is_deterministic_and_recorded(one_point):
    system, profile = load_system("dual_puma560_rod"), PlantProfile.realistic()
    a = synthesis.synthesise(system, "track", profile, 0.007, _start(system, profile))
    b = synthesis.synthesise(system, "track", profile, 0.007, _start(system, profile))
    assert a.gains == b.gains
    rec = a.record()
    json.dumps(rec)  # plain JSON
    assert set(rec["gains"]) == set(synthesis.FIELDS)
    assert rec["margins"]["joint"]["gm_db"] >= synthesis.GM_MIN_DB
    assert {"position", "internal"} <= set(rec["margins"])  # the law's channels, reported
    assert rec["predicted_rms"]["force"] > 0.0


def test_press_takes_the_contact_gains_before_the_pose_integral(one_point):
    """On a pushing experiment the search ranks the contact candidates (K_v, the largest K_f
    keeping the margins) of each internal candidate first and tries the pose integrals on the
    best of them only: the result's contact gains are that best candidate's, rebuilt here from
    the result with its contact and pose-integral terms off, and its K_iz is one of the grid's
    (ω_i K_p) that keeps the margins."""
    system, profile = load_system("dual_puma560_rod"), PlantProfile.realistic()
    res = synthesis.synthesise(system, "press", profile, 0.007, _start(system, profile, "press"))
    assert res.met, res.failing
    g = res.gains
    cd = lm.cell_directions(system)
    dist = cmg.Disturbances.of_profile(profile, system, cd.cell, X=cd.X)
    ev = synthesis._Evaluator(system, cd, lm.Operating.of_profile(profile, 0.007), dist)
    gi = dataclasses.replace(
        g, kf=(0.0, 0.0), ki=(0.0, 0.0), kv=(0.0, 0.0), ki_z=(0.0,) * len(g.ki_z)
    )
    candidates = synthesis._contacts(gi, synthesis.damped_mass(cd.cell), ev)
    best = min(candidates, key=ev.ranked)
    assert (g.kv, g.kf, g.ki) == (best.kv, best.kf, best.ki)
    allowed = {tuple(float(f"{wi * kp:.4g}") for kp in g.kp) for wi in synthesis.POSE_INTEGRAL_WI}
    assert tuple(g.ki_z) in allowed
    assert ev.ranked(g)[0] == 0.0  # the pose integral kept every floor


def test_key_follows_what_the_synthesis_reads():
    system = load_system("dual_puma560_rod")
    p = PlantProfile.realistic()
    k = gain_tables.key(system, "track", p, 0.007)
    assert k == gain_tables.key(system, "track", PlantProfile.realistic(seed=5), 0.007)
    assert k != gain_tables.key(system, "press", p, 0.007)
    assert k != gain_tables.key(system, "track", p, 0.001)
    stiffer = dataclasses.replace(p, grasp=dataclasses.replace(p.grasp, k_t=2e6))
    assert k != gain_tables.key(system, "track", stiffer, 0.007)
    heavier = dataclasses.replace(
        system, object=dataclasses.replace(system.object, mass=system.object.mass * 1.1)
    )
    assert k != gain_tables.key(heavier, "track", p, 0.007)


def test_cache_is_written_once_and_a_bad_file_is_replaced(monkeypatch, tmp_path):
    system, profile = load_system("dual_puma560_rod"), PlantProfile.realistic()
    monkeypatch.setattr(gain_tables, "user_cache", lambda: tmp_path)
    calls = []
    real = synthesis.synthesise

    def counted(*a, **kw):
        calls.append(1)
        monkeypatch.setattr(synthesis, "DOB_HZ", (1.0,))
        monkeypatch.setattr(synthesis, "WRIST_HZ", (10.0,))
        return real(*a, **kw)

    monkeypatch.setattr(synthesis, "synthesise", counted)
    e1 = gain_tables.synthesised(
        system, "track", profile, 0.007, _start(system, profile), progress=lambda m: None
    )
    e2 = gain_tables.synthesised(
        system, "track", profile, 0.007, _start(system, profile), progress=lambda m: None
    )
    assert e1 == e2 and len(calls) == 1
    (path,) = (tmp_path / "gains").glob("*.json")
    assert not list((tmp_path / "gains").glob(".*.tmp"))  # the atomic write left no temp file
    path.write_text("{ not json")
    e3 = gain_tables.synthesised(
        system, "track", profile, 0.007, _start(system, profile), progress=lambda m: None
    )
    assert e3["gains"] == e1["gains"] and len(calls) == 2
    # derive with design="synthesis" takes them (and keeps the law's structure)
    d = derive(system, "track", profile, design="synthesis")
    assert d.design == "synthesis" and d.synthesis["key"] == e1["key"]
    assert d.gains.kp == tuple(e1["gains"]["kp"]) and d.gains.s_e == (1, 1, 1, 1, 1, 1)
    with pytest.raises(ValueError, match="design"):
        derive(system, "track", profile, design="guess")


def test_multiarm_gains_prints_what_it_synthesised(one_point, monkeypatch, tmp_path, capsys):
    from generator.cli import main

    monkeypatch.setattr(gain_tables, "user_cache", lambda: tmp_path)
    rc = main(["gains", "--experiments", "track", "--json"])
    (entry,) = json.loads(capsys.readouterr().out)
    assert rc == (0 if entry["met"] else 1)
    assert entry["experiment"] == "track" and entry["period_s"] == 0.007
    assert main(["gains", "--experiments", "track"]) == rc  # cached: the same, as text
    text = capsys.readouterr().out
    assert "margins: joint" in text and "predicted RMS" in text
