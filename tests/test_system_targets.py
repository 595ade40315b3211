"""Targets per system as data: a system file's ``[targets.<experiment>]`` replaces the default
limits of the realistic profile's targets it names (``metrics.targets``, printed by
``multiarm simulate``), and is validated like every other field."""

from __future__ import annotations

import pytest

from generator.description.fields import DescriptionError
from generator.description.system import TARGET_NAMES, load_system
from generator.simulation.experiments import metrics as mt

from helpers import example_system_with


def test_a_system_sets_its_own_limits(tmp_path):
    path = example_system_with(tmp_path, "[targets.track]\ninternal_force_rms_N = 1.5\n")
    system = load_system(path)
    assert system.target_limits("track") == {"internal_force_rms_N": 1.5}
    assert system.target_limits("press") == {}
    m = {"internal_force_rms_N": 1.2, "position_rms_mm": 0.5}
    rows = {
        t.name: t
        for t in mt.targets(m, "track", profile="realistic", limits={"internal_force_rms_N": 1.5})
    }
    assert rows["internal_force_rms_N"].limit == 1.5 and rows["internal_force_rms_N"].passed
    assert "system's" in rows["internal_force_rms_N"].text
    assert rows["position_rms_mm"].limit == 1.0  # the others keep the default
    default = {t.name: t for t in mt.targets(m, "track", profile="realistic")}
    assert not default["internal_force_rms_N"].passed


def test_a_named_hardware_has_its_own_limits(tmp_path):
    """``[targets.<hardware>.<experiment>]`` applies on that named hardware only, over the
    file's general limits; a hardware changed from its named one ("paper+custom") or none takes
    the general ones."""
    text = (
        "[targets.track]\nposition_rms_mm = 2.0\ninternal_force_rms_N = 1.2\n"
        "[targets.paper.track]\ninternal_force_rms_N = 1.5\ninternal_moment_rms_Nm = 0.3\n"
    )
    system = load_system(example_system_with(tmp_path, text))
    general = {"position_rms_mm": 2.0, "internal_force_rms_N": 1.2}
    assert system.target_limits("track", "paper") == {
        **general,
        "internal_force_rms_N": 1.5,
        "internal_moment_rms_Nm": 0.3,
    }
    assert system.target_limits("track", "modern") == general
    assert system.target_limits("track", "paper+custom") == general
    assert system.target_limits("track") == general
    assert system.target_limits("press", "paper") == {}


def test_the_paper_cells_targets_on_the_papers_hardware():
    """The dual and triple PUMA presets carry issue 26's internal-wrench targets for the paper's
    hardware (1.5 N, 0.3 N m RMS); on any other hardware the original 1 N / 0.1 N m hold."""
    for name in ("dual_puma560_rod", "triple_puma560_plate"):
        system = load_system(name)
        paper = system.target_limits("track", "paper")
        assert paper == {"internal_force_rms_N": 1.5, "internal_moment_rms_Nm": 0.3}, name
        assert system.target_limits("track", "modern") == {}, name
        m = {"internal_force_rms_N": 1.4, "internal_moment_rms_Nm": 0.19}
        rows = {t.name: t for t in mt.targets(m, "track", profile="realistic", limits=paper)}
        assert rows["internal_force_rms_N"].passed and rows["internal_moment_rms_Nm"].passed
        rows = {t.name: t for t in mt.targets(m, "track", profile="realistic")}
        assert not rows["internal_force_rms_N"].passed


def test_every_settable_target_is_a_target():
    for exp, names in TARGET_NAMES.items():
        emitted = {t.name for t in mt.targets({}, exp, profile="realistic")}
        assert set(names) <= emitted, (exp, set(names) - emitted)


@pytest.mark.parametrize(
    "text, words",
    [
        ("[targets.track]\ninternal_force_rms_N = 0.0\n", "targets.track.internal_force_rms_N"),
        ("[targets.track]\ninternal_force = 1.0\n", "internal_force"),
        ("[targets.juggle]\nposition_rms_mm = 1.0\n", "juggle"),
        ('[targets.press]\ncontact_hold_rms_N = "small"\n', "contact_hold_rms_N"),
        ("[targets.vintage.track]\nposition_rms_mm = 1.0\n", "vintage"),
        ("[targets.paper.juggle]\nposition_rms_mm = 1.0\n", "juggle"),
        ("[targets.modern.track]\ninternal_force = 1.0\n", "internal_force"),
    ],
)
def test_bad_targets_are_refused(tmp_path, text, words):
    with pytest.raises(DescriptionError, match=words):
        load_system(example_system_with(tmp_path, text))
