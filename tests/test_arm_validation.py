"""Every validation error of the arm loader: DescriptionError naming the file, the dotted field and
the problem.

Each case starts from a minimal valid arm (a 3-joint DH arm, or a small URDF arm with a branch
off the chain) and breaks exactly one thing, so a case passing proves the loader rejects that one
mistake, at that field, for that reason. The base arms themselves are checked to load.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tomli_w import dumps as to_toml

from generator.description.arm import load_arm, preset_names
from generator.description.fields import DescriptionError

from helpers import DELETE, edited, expect_description_error
from helpers import write_toml as write

# --------------------------------------------------------------------------------------------
# Cases edit a Python dict (helpers.edited), the file on disk (helpers.write_toml) is what
# the loader reads.

DH_BASE = {
    "name": "tiny",
    "convention": "dh",
    "source": "test",
    "tool": {"xyz": [0.0, 0.0, 0.05], "rpy": [0, 0, 90]},
    "joints": [
        {
            "name": "j1",
            "a": 0.0,
            "d": 0.1,
            "alpha": 90,
            "limits": [-170, 170],
            "mass": 1.0,
            "com": [0, 0, 0],
            "inertia": [0.1, 0.1, 0.1],
        },
        {
            "name": "j2",
            "a": 0.3,
            "d": 0.0,
            "alpha": 0,
            "mass": 2.0,
            "com": [-0.15, 0, 0],
            "inertia": [0.01, 0.05, 0.05],
            "armature": 0.2,
            "viscous": 0.5,
            "coulomb": [0.1, -0.1],
        },
        {
            "name": "j3",
            "type": "prismatic",
            "a": 0.0,
            "d": 0.0,
            "alpha": 0,
            "theta": 90,
            "limits": [0.0, 0.4],
            "mass": 0.5,
            "inertia": [0.01, 0.01, 0.01],
            "motor": {
                "inertia": 1e-4,
                "gear_ratio": -50.0,
                "viscous": 1e-3,
                "coulomb": [0.01, -0.02],
            },
        },
    ],
    "configurations": {"home": [0, 45, 0.1]},
}


def expect_error(path, field: str, problem: str) -> DescriptionError:
    """Load the arm ``path``; it must fail at ``field`` with a problem containing ``problem``
    (``helpers.expect_description_error``)."""
    return expect_description_error(load_arm, path, field, problem)


def test_base_dh_arm_is_valid(tmp_path):
    arm = load_arm(write(tmp_path, DH_BASE))
    assert arm.n == 3 and [j.kind for j in arm.joints] == ["revolute", "revolute", "prismatic"]
    assert np.allclose(arm.configurations["home"], [0, math.pi / 4, 0.1])
    assert arm.joints[2].armature == pytest.approx(50.0**2 * 1e-4)


def test_description_error_is_a_value_error():
    err = DescriptionError("f.toml", "joints[2].inertia", "bad")
    assert isinstance(err, ValueError)
    assert (err.file, err.field, err.problem) == ("f.toml", "joints[2].inertia", "bad")
    assert str(err) == "f.toml: joints[2].inertia: bad"


J = "joints"
NOT_SYMMETRIC = [[0.1, 0.01, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]
NOT_PSD_3X3 = [[0.1, 0.2, 0.0], [0.2, 0.1, 0.0], [0.0, 0.0, 0.1]]

# id: (edits, field, problem)
DH_CASES = {
    # --- top level
    "unknown top-level key": ([(("colour",), "red")], "colour", "unknown key"),
    "missing name": ([(("name",), DELETE)], "name", "missing required key"),
    "missing convention": ([(("convention",), DELETE)], "convention", "missing required key"),
    "name not a string": ([(("name",), 3)], "name", "expected a string"),
    "name with a space": ([(("name",), "my arm")], "name", "must be a C identifier"),
    "name starting with a digit": ([(("name",), "2arm")], "name", "must be a C identifier"),
    "name with a non-ASCII letter": (
        [(("name",), "bras_articulé")],
        "name",
        "must be a C identifier",
    ),
    "empty name": ([(("name",), "")], "name", "must be a C identifier"),
    "bad convention": ([(("convention",), "craig")], "convention", "is not one of"),
    "convention not a string": ([(("convention",), 1)], "convention", "expected a string"),
    "source not a string": ([(("source",), 5)], "source", "expected a string"),
    "tool not a table": ([(("tool",), [0, 0, 0])], "tool", "expected a table"),
    "unknown key in tool": ([(("tool", "quat"), [1, 0, 0, 0])], "tool.quat", "unknown key"),
    "tool xyz wrong length": (
        [(("tool", "xyz"), [0, 0])],
        "tool.xyz",
        "expected a list of 3 numbers",
    ),
    "tool rpy string entry": (
        [(("tool", "rpy"), [0, "90", 0])],
        "tool.rpy[1]",
        "expected a number",
    ),
    "tool xyz non-finite": ([(("tool", "xyz"), [0, 0, math.inf])], "tool.xyz[2]", "must be finite"),
    "urdf key on a DH arm": ([(("urdf",), "arm.urdf")], "urdf", "only allowed with convention"),
    "base_link on a DH arm": (
        [(("base_link",), "base")],
        "base_link",
        "only allowed with convention",
    ),
    "tip_link on a DH arm": ([(("tip_link",), "tip")], "tip_link", "only allowed with convention"),
    "joints missing": ([((J,), DELETE)], "joints", "expected a non-empty array"),
    "joints empty": ([((J,), [])], "joints", "expected a non-empty array"),
    "joints a table": ([((J,), {"a": 0})], "joints", "expected a non-empty array"),
    "joint not a table": ([((J,), [1, 2])], "joints[0]", "expected a table"),
    "duplicate joint names": ([((J, 2, "name"), "j1")], "joints[2].name", "duplicate joint name"),
    "configurations not a table": (
        [(("configurations",), [0, 0, 0])],
        "configurations",
        "expected a table",
    ),
    "configuration of wrong length": (
        [(("configurations", "home"), [0, 45])],
        "configurations.home",
        "expected a list of 3 numbers",
    ),
    "configuration too long": (
        [(("configurations", "home"), [0, 45, 0, 0])],
        "configurations.home",
        "expected a list of 3 numbers",
    ),
    "configuration string entry": (
        [(("configurations", "home"), [0, "45", 0])],
        "configurations.home[1]",
        "expected a number",
    ),
    # --- inside a joint: keys and types
    "unknown key in joint": ([((J, 1, "lenght"), 0.3)], "joints[1].lenght", "unknown key"),
    "missing a": ([((J, 1, "a"), DELETE)], "joints[1].a", "missing required key"),
    "missing d": ([((J, 0, "d"), DELETE)], "joints[0].d", "missing required key"),
    "missing alpha": ([((J, 2, "alpha"), DELETE)], "joints[2].alpha", "missing required key"),
    "a is a string": ([((J, 1, "a"), "0.3")], "joints[1].a", "expected a number"),
    "d is a bool": ([((J, 0, "d"), True)], "joints[0].d", "expected a number"),
    "alpha is a list": ([((J, 0, "alpha"), [90])], "joints[0].alpha", "expected a number"),
    "a is nan": ([((J, 1, "a"), math.nan)], "joints[1].a", "must be finite"),
    "alpha is inf": ([((J, 0, "alpha"), math.inf)], "joints[0].alpha", "must be finite"),
    "d is -inf": ([((J, 0, "d"), -math.inf)], "joints[0].d", "must be finite"),
    "offset is a string": ([((J, 1, "offset"), "10")], "joints[1].offset", "expected a number"),
    "prismatic offset is nan": (
        [((J, 2, "offset"), math.nan)],
        "joints[2].offset",
        "must be finite",
    ),
    "prismatic theta is a bool": (
        [((J, 2, "theta"), False)],
        "joints[2].theta",
        "expected a number",
    ),
    "bad joint type": ([((J, 1, "type"), "spherical")], "joints[1].type", "is not one of"),
    "joint type not a string": ([((J, 1, "type"), 1)], "joints[1].type", "expected a string"),
    "theta on a revolute joint": ([((J, 1, "theta"), 30)], "joints[1].theta", "use offset"),
    "joint name not a string": ([((J, 1, "name"), 7)], "joints[1].name", "expected a string"),
    # --- inertial
    "negative mass": ([((J, 1, "mass"), -2.0)], "joints[1].mass", "must be >= 0"),
    "mass is a string": ([((J, 1, "mass"), "2")], "joints[1].mass", "expected a number"),
    "mass is a bool": ([((J, 1, "mass"), True)], "joints[1].mass", "expected a number"),
    "mass is inf": ([((J, 1, "mass"), math.inf)], "joints[1].mass", "must be finite"),
    "com wrong length": (
        [((J, 1, "com"), [0, 0])],
        "joints[1].com",
        "expected a list of 3 numbers",
    ),
    "com bool entry": ([((J, 1, "com"), [0, 0, True])], "joints[1].com[2]", "expected a number"),
    "com nan entry": ([((J, 1, "com"), [math.nan, 0, 0])], "joints[1].com[0]", "must be finite"),
    "inertia wrong length": (
        [((J, 1, "inertia"), [0.1, 0.1, 0.1, 0.0])],
        "joints[1].inertia",
        "expected [Ixx, Iyy, Izz]",
    ),
    "inertia not a list": (
        [((J, 1, "inertia"), 0.1)],
        "joints[1].inertia",
        "expected [Ixx, Iyy, Izz]",
    ),
    "inertia string entry": (
        [((J, 1, "inertia"), [0.1, "0.1", 0.1])],
        "joints[1].inertia[1]",
        "expected a number",
    ),
    "inertia 3x3 row wrong length": (
        [((J, 1, "inertia"), [[0.1, 0, 0], [0, 0.1], [0, 0, 0.1]])],
        "joints[1].inertia[1]",
        "expected a list of 3 numbers",
    ),
    "inertia 3x3 string entry": (
        [((J, 1, "inertia"), [[0.1, 0, 0], [0, 0.1, "0"], [0, 0, 0.1]])],
        "joints[1].inertia[1][2]",
        "expected a number",
    ),
    "inertia 3x3 not symmetric": (
        [((J, 1, "inertia"), NOT_SYMMETRIC)],
        "joints[1].inertia",
        "not symmetric",
    ),
    "inertia not PSD (diagonal)": (
        [((J, 1, "inertia"), [0.1, 0.1, -0.01])],
        "joints[1].inertia",
        "not positive semi-definite",
    ),
    "inertia not PSD (products)": (
        [((J, 1, "inertia"), [0.1, 0.1, 0.1, 0.2, 0.0, 0.0])],
        "joints[1].inertia",
        "not positive semi-definite",
    ),
    "inertia not PSD (3x3)": (
        [((J, 1, "inertia"), NOT_PSD_3X3)],
        "joints[1].inertia",
        "not positive semi-definite",
    ),
    "inertia violates the triangle inequality": (
        [((J, 1, "inertia"), [0.01, 0.01, 0.05])],
        "joints[1].inertia",
        "triangle inequality",
    ),
    "inertia (3x3, rotated) violates the triangle inequality": (
        # principal moments (0.01, 0.01, 0.05) about axes turned 45 degrees about z
        [((J, 1, "inertia"), [[0.03, 0.02, 0.0], [0.02, 0.03, 0.0], [0.0, 0.0, 0.01]])],
        "joints[1].inertia",
        "triangle inequality",
    ),
    "waiver does not waive PSD": (
        [((J, 1, "inertia"), [0.1, 0.1, -0.01]), ((J, 1, "non_physical_inertia"), True)],
        "joints[1].inertia",
        "not positive semi-definite",
    ),
    "waiver does not waive symmetry": (
        [((J, 1, "inertia"), NOT_SYMMETRIC), ((J, 1, "non_physical_inertia"), True)],
        "joints[1].inertia",
        "not symmetric",
    ),
    "waiver is not a bool": (
        [((J, 1, "non_physical_inertia"), 1)],
        "joints[1].non_physical_inertia",
        "expected true or false",
    ),
    # --- limits
    "limits lower == upper": (
        [((J, 0, "limits"), [10, 10])],
        "joints[0].limits",
        "must be below upper limit",
    ),
    "limits lower > upper": (
        [((J, 0, "limits"), [20, -20])],
        "joints[0].limits",
        "must be below upper limit",
    ),
    "prismatic limits lower > upper": (
        [((J, 2, "limits"), [0.4, 0.0])],
        "joints[2].limits",
        "must be below upper limit",
    ),
    "limits wrong length": (
        [((J, 0, "limits"), [0])],
        "joints[0].limits",
        "expected a list of 2 numbers",
    ),
    "limits infinite": (
        [((J, 0, "limits"), [-170, math.inf])],
        "joints[0].limits[1]",
        "must be finite",
    ),
    # --- joint torque limit
    "effort zero": ([((J, 1, "effort"), 0.0)], "joints[1].effort", "must be positive"),
    "effort negative": ([((J, 0, "effort"), -50.0)], "joints[0].effort", "must be positive"),
    "effort infinite": ([((J, 1, "effort"), math.inf)], "joints[1].effort", "must be finite"),
    "effort nan": ([((J, 2, "effort"), math.nan)], "joints[2].effort", "must be finite"),
    "effort a string": ([((J, 1, "effort"), "100")], "joints[1].effort", "expected a number"),
    "effort a bool": ([((J, 1, "effort"), True)], "joints[1].effort", "expected a number"),
    "effort a list": ([((J, 1, "effort"), [100])], "joints[1].effort", "expected a number"),
    # --- joint speed limit
    "velocity zero": ([((J, 1, "velocity"), 0.0)], "joints[1].velocity", "must be positive"),
    "velocity negative": ([((J, 0, "velocity"), -90)], "joints[0].velocity", "must be positive"),
    "velocity infinite": ([((J, 1, "velocity"), math.inf)], "joints[1].velocity", "must be finite"),
    "velocity nan": ([((J, 2, "velocity"), math.nan)], "joints[2].velocity", "must be finite"),
    "velocity a string": ([((J, 1, "velocity"), "90")], "joints[1].velocity", "expected a number"),
    # --- joint-side drive
    "negative armature": ([((J, 1, "armature"), -0.1)], "joints[1].armature", "must be >= 0"),
    "armature is a string": (
        [((J, 1, "armature"), "0.1")],
        "joints[1].armature",
        "expected a number",
    ),
    "negative viscous": ([((J, 1, "viscous"), -0.5)], "joints[1].viscous", "must be >= 0"),
    "coulomb Tc+ < 0": (
        [((J, 1, "coulomb"), [-0.1, -0.1])],
        "joints[1].coulomb[0]",
        "Tc+ (positive velocity) must be >= 0",
    ),
    "coulomb Tc- > 0": (
        [((J, 1, "coulomb"), [0.1, 0.1])],
        "joints[1].coulomb[1]",
        "Tc- (negative velocity) must be <= 0",
    ),
    "coulomb wrong length": (
        [((J, 1, "coulomb"), [0.1])],
        "joints[1].coulomb",
        "expected a list of 2 numbers",
    ),
    "coulomb a number": (
        [((J, 1, "coulomb"), 0.1)],
        "joints[1].coulomb",
        "expected a list of 2 numbers",
    ),
    # --- motor table
    "motor not a table": ([((J, 2, "motor"), 5)], "joints[2].motor", "expected a table"),
    "unknown key in motor": (
        [((J, 2, "motor", "ratio"), 50)],
        "joints[2].motor.ratio",
        "unknown key",
    ),
    "motor missing gear_ratio": (
        [((J, 2, "motor", "gear_ratio"), DELETE)],
        "joints[2].motor.gear_ratio",
        "missing required key",
    ),
    "zero gear ratio": (
        [((J, 2, "motor", "gear_ratio"), 0)],
        "joints[2].motor.gear_ratio",
        "must be non-zero",
    ),
    "gear ratio is a string": (
        [((J, 2, "motor", "gear_ratio"), "50")],
        "joints[2].motor.gear_ratio",
        "expected a number",
    ),
    "gear ratio is nan": (
        [((J, 2, "motor", "gear_ratio"), math.nan)],
        "joints[2].motor.gear_ratio",
        "must be finite",
    ),
    "negative motor inertia": (
        [((J, 2, "motor", "inertia"), -1e-4)],
        "joints[2].motor.inertia",
        "must be >= 0",
    ),
    "negative motor viscous": (
        [((J, 2, "motor", "viscous"), -1e-3)],
        "joints[2].motor.viscous",
        "must be >= 0",
    ),
    "motor coulomb Tc+ < 0": (
        [((J, 2, "motor", "coulomb"), [-0.01, -0.02])],
        "joints[2].motor.coulomb[0]",
        "Tc+",
    ),
    "motor coulomb Tc- > 0": (
        [((J, 2, "motor", "coulomb"), [0.01, 0.02])],
        "joints[2].motor.coulomb[1]",
        "Tc-",
    ),
    "motor and joint-side armature": (
        [((J, 2, "armature"), 0.1)],
        "joints[2].armature",
        "either a motor table or joint-side values",
    ),
    "motor and joint-side viscous": (
        [((J, 2, "viscous"), 0.1)],
        "joints[2].viscous",
        "either a motor table or joint-side values",
    ),
    "motor and joint-side coulomb": (
        [((J, 2, "coulomb"), [0.1, -0.1])],
        "joints[2].coulomb",
        "either a motor table or joint-side values",
    ),
}


@pytest.mark.parametrize("edits, field, problem", list(DH_CASES.values()), ids=list(DH_CASES))
def test_dh_arm_error(tmp_path, edits, field, problem):
    expect_error(write(tmp_path, edited(DH_BASE, *edits)), field, problem)


def test_waiver_accepts_only_the_triangle_inequality(tmp_path):
    """non_physical_inertia = true lets a PSD tensor that breaks the triangle inequality through
    unchanged (and, as the cases above show, nothing else)."""
    bad = [0.01, 0.01, 0.05]
    arm = load_arm(
        write(
            tmp_path,
            edited(DH_BASE, ((J, 1, "inertia"), bad), ((J, 1, "non_physical_inertia"), True)),
        )
    )
    # alpha of joint 2 is 0, so the DH link frame and the joint frame have the same axes.
    assert np.allclose(arm.joints[1].link.inertia, np.diag(bad), atol=0, rtol=0)


def test_effort_is_read_and_defaults_to_none(tmp_path):
    arm = load_arm(
        write(tmp_path, edited(DH_BASE, ((J, 0, "effort"), 120), ((J, 2, "effort"), 350.5)))
    )
    assert arm.joints[0].effort == 120.0 and arm.joints[2].effort == 350.5
    assert arm.joints[1].effort == math.inf  # not given: no limit
    np.testing.assert_array_equal(arm.effort, [120.0, math.inf, 350.5])
    assert np.all(load_arm(write(tmp_path, DH_BASE)).effort == math.inf)


def test_velocity_is_read_in_degrees_per_second_and_defaults_to_none(tmp_path):
    """`velocity` is deg/s for a revolute joint (like every angle of an arm file), m/s for a
    prismatic one; ArmDescription.velocity is rad/s (m/s), inf where none is given."""
    arm = load_arm(
        write(tmp_path, edited(DH_BASE, ((J, 0, "velocity"), 180), ((J, 2, "velocity"), 0.25)))
    )
    np.testing.assert_array_equal(arm.velocity, [math.pi, math.inf, 0.25])
    assert np.all(load_arm(write(tmp_path, DH_BASE)).velocity == math.inf)
    mdh = edited(DH_BASE, (("convention",), "mdh"), ((J, 1, "velocity"), 90))
    assert load_arm(write(tmp_path, mdh)).joints[1].velocity == math.pi / 2


def test_preset_speed_limits():
    """The PUMA 560 preset gives none (no sourced value, see the preset's header); the Panda's
    come from its URDF: 2.175 rad/s (joints 1-4), 2.61 rad/s (5-7)."""
    assert np.all(load_arm("puma560").velocity == math.inf)
    np.testing.assert_array_equal(load_arm("panda").velocity, [2.175] * 4 + [2.61] * 3)


def test_preset_torque_limits():
    np.testing.assert_array_equal(load_arm("puma560").effort, [97.6, 186.4, 89.4, 24.2, 20.1, 21.3])
    np.testing.assert_array_equal(load_arm("panda").effort, [87, 87, 87, 87, 12, 12, 12])


def test_theta_is_allowed_on_a_prismatic_joint(tmp_path):
    arm = load_arm(write(tmp_path, edited(DH_BASE, ((J, 2, "theta"), 30))))
    assert arm.joints[2].kind == "prismatic"


def test_toml_syntax_error(tmp_path):
    path = write(tmp_path, to_toml(DH_BASE) + "\n[[joints]\na = 1\n")
    expect_error(path, "<toml>", "")
    # A duplicated key is a TOML error too, not a silent overwrite.
    path = write(
        tmp_path, to_toml(DH_BASE).replace('name = "tiny"', 'name = "tiny"\nname = "other"')
    )
    expect_error(path, "<toml>", "")


def test_file_not_utf8(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_bytes(
        to_toml(DH_BASE).replace('source = "test"', 'source = "t\xe9st"').encode("latin-1")
    )
    expect_error(path, "<toml>", "not valid UTF-8")


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.toml"
    err = expect_error(path, "", "no such file and no arm preset of that name")
    assert "puma560" in err.problem  # it lists the presets


def test_directory_is_not_a_file(tmp_path):
    expect_error(tmp_path, "", "no such file")


def test_unknown_preset():
    with pytest.raises(DescriptionError) as info:
        load_arm("puma561")
    err = info.value
    assert (err.file, err.field) == ("puma561", "")
    assert "did you mean 'puma560'?" in str(err)
    assert str(preset_names()) in err.problem


def test_presets_load():
    assert {"puma560", "panda"} <= set(preset_names())
    for name in preset_names():
        assert load_arm(name).path == f"<preset {name}>"


# --------------------------------------------------------------------------------------------
# URDF arms


def _inertial(mass="1.0", ixx="0.01", iyy="0.01", izz="0.01", ixy="0"):
    return (
        f'<inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="0" iyz="0"/>'
        f"</inertial>"
    )


def urdf_text(
    l2_inertial: str | None = None,
    j2_type: str = "revolute",
    j2_limit: str | None = None,
    j1_dynamics: str = "",
) -> str:
    """world -(fixed, offset)- base -j1- l1 -j2- l2 -(fixed)- tip, and a branch l1 -side- side_link.
    No joint shares a name with a link."""
    limit = '<limit lower="-2" upper="2" effort="10" velocity="1"/>'
    if j2_limit is None:
        j2_limit = limit if j2_type != "continuous" else ""
    return f"""<?xml version="1.0"?>
<robot name="mini">
  <link name="world"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/></joint>
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>{limit}{j1_dynamics}</joint>
  <link name="l1">{_inertial()}</link>
  <joint name="j2" type="{j2_type}"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/>{j2_limit}</joint>
  <link name="l2">{l2_inertial or _inertial()}</link>
  <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/></joint>
  <link name="tip"/>
  <joint name="side" type="revolute"><parent link="l1"/><child link="side_link"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>{limit}</joint>
  <link name="side_link">{_inertial(mass="0.2")}</link>
</robot>
"""


URDF_BASE = {
    "name": "mini",
    "convention": "urdf",
    "urdf": "mini.urdf",
    "base_link": "world",
    "tip_link": "tip",
    "joints": [
        {"name": "j1", "armature": 0.1, "limits": [-90, 90]},
        {"name": "j2", "motor": {"inertia": 1e-4, "gear_ratio": 100.0}},
    ],
}


@pytest.fixture
def urdf_dir(tmp_path):
    (tmp_path / "mini.urdf").write_text(urdf_text())
    return tmp_path


def test_base_urdf_arm_is_valid(urdf_dir):
    arm = load_arm(write(urdf_dir, URDF_BASE))
    assert [j.name for j in arm.joints] == ["j1", "j2"]  # "side" is locked
    assert arm.joints[0].armature == 0.1 and arm.joints[1].armature == pytest.approx(1.0)
    assert arm.joints[0].upper == pytest.approx(math.pi / 2)


def test_urdf_dynamics_give_the_friction_and_entries_override_key_by_key(tmp_path):
    """<dynamics damping friction> become viscous and symmetric Coulomb friction; a [[joints]]
    entry replaces only the keys it gives, a motor table all three."""
    (tmp_path / "mini.urdf").write_text(
        urdf_text(j1_dynamics='<dynamics damping="0.5" friction="0.2"/>')
    )
    arm = load_arm(write(tmp_path, URDF_BASE))
    j1, j2 = arm.joints
    assert (j1.armature, j1.viscous, j1.coulomb) == (0.1, 0.5, (0.2, -0.2))
    assert (j2.viscous, j2.coulomb) == (0.0, (0.0, 0.0))  # motor table: all three
    arm = load_arm(write(tmp_path, edited(URDF_BASE, ((J, 0, "viscous"), 0.05))))
    assert (arm.joints[0].viscous, arm.joints[0].coulomb) == (0.05, (0.2, -0.2))
    plain = load_arm(write(urdf_dir_text(tmp_path, urdf_text()), URDF_BASE))
    assert plain.joints[0].viscous == 0.0 and not plain.has_friction


def urdf_dir_text(tmp_path, text):
    sub = tmp_path / "plain"
    sub.mkdir(exist_ok=True)
    (sub / "mini.urdf").write_text(text)
    return sub


URDF_CASES = {
    "DH key on a URDF joint": ([((J, 0, "a"), 0.1)], "joints[0].a", "unknown key"),
    "unknown key on a URDF joint": ([((J, 0, "offset"), 10)], "joints[0].offset", "unknown key"),
    "unknown top-level key": ([(("dh",), True)], "dh", "unknown key"),
    "missing urdf": ([(("urdf",), DELETE)], "urdf", "missing required key"),
    "missing tip_link": ([(("tip_link",), DELETE)], "tip_link", "missing required key"),
    "urdf not a string": ([(("urdf",), 1)], "urdf", "expected a string"),
    "tip_link not a string": ([(("tip_link",), ["tip"])], "tip_link", "expected a string"),
    "URDF file not found": ([(("urdf",), "missing.urdf")], "urdf", "not found"),
    "example-robot-data file not found": (
        [(("urdf",), "example-robot-data:nope/robot.urdf")],
        "urdf",
        "not found",
    ),
    "unknown tip link": ([(("tip_link",), "hand")], "tip_link", "no link 'hand'"),
    "tip link naming a joint": ([(("tip_link",), "j2")], "tip_link", "no link 'j2'"),
    "tip link fixed to the root": ([(("tip_link",), "base")], "tip_link", "no joint moves it"),
    "unknown base link": (
        [(("base_link",), "ground")],
        "base_link",
        "is not a link fixed to the URDF root",
    ),
    "base link on the chain": (
        [(("base_link",), "l1")],
        "base_link",
        "is not a link fixed to the URDF root",
    ),
    "base link naming a joint": (
        [(("base_link",), "mount")],
        "base_link",
        "is not a link fixed to the URDF root",
    ),
    "base_link not a string": ([(("base_link",), 0)], "base_link", "expected a string"),
    "joints not an array": ([((J,), {"name": "j1"})], "joints", "expected an array of tables"),
    "override without a name": (
        [((J, 0, "name"), DELETE)],
        "joints[0].name",
        "missing required key",
    ),
    "override naming a joint off the chain": (
        [((J, 1, "name"), "side")],
        "joints",
        "no joint named ['side']",
    ),
    "override naming no joint": ([((J, 1, "name"), "j9")], "joints", "no joint named ['j9']"),
    "override naming a fixed joint": (
        [((J, 1, "name"), "tip_joint")],
        "joints",
        "no joint named ['tip_joint']",
    ),
    "duplicate override": ([((J, 1, "name"), "j1")], "joints[1].name", "duplicate joint name"),
    "override limits lower >= upper": (
        [((J, 0, "limits"), [90, -90])],
        "joints[0].limits",
        "must be below upper limit",
    ),
    "override limits wrong length": (
        [((J, 0, "limits"), [90])],
        "joints[0].limits",
        "expected a list of 2 numbers",
    ),
    "override negative armature": (
        [((J, 0, "armature"), -1.0)],
        "joints[0].armature",
        "must be >= 0",
    ),
    "override motor and armature": (
        [((J, 1, "armature"), 1.0)],
        "joints[1].armature",
        "either a motor table or joint-side values",
    ),
    "override zero gear ratio": (
        [((J, 1, "motor", "gear_ratio"), 0.0)],
        "joints[1].motor.gear_ratio",
        "must be non-zero",
    ),
    "override coulomb sign": ([((J, 0, "coulomb"), [0.1, 0.2])], "joints[0].coulomb[1]", "Tc-"),
    "override effort zero": ([((J, 0, "effort"), 0)], "joints[0].effort", "must be positive"),
    "override effort infinite": (
        [((J, 1, "effort"), math.inf)],
        "joints[1].effort",
        "must be finite",
    ),
    "override effort a string": (
        [((J, 1, "effort"), "10")],
        "joints[1].effort",
        "expected a number",
    ),
    "override velocity zero": ([((J, 0, "velocity"), 0)], "joints[0].velocity", "must be positive"),
    "override velocity nan": (
        [((J, 1, "velocity"), math.nan)],
        "joints[1].velocity",
        "must be finite",
    ),
    "configuration of wrong length": (
        [(("configurations",), {"home": [0, 0, 0]})],
        "configurations.home",
        "expected a list of 2 numbers",
    ),
    "name not an identifier": ([(("name",), "mini-arm")], "name", "must be a C identifier"),
}


@pytest.mark.parametrize("edits, field, problem", list(URDF_CASES.values()), ids=list(URDF_CASES))
def test_urdf_arm_error(urdf_dir, edits, field, problem):
    expect_error(write(urdf_dir, edited(URDF_BASE, *edits)), field, problem)


URDF_FILE_CASES = {
    "malformed URDF": ("<robot name='x'><link", "urdf", "cannot read mini.urdf"),
    "continuous joint": (
        urdf_text(j2_type="continuous"),
        "urdf",
        "only revolute (with limits) and prismatic",
    ),
    "floating joint": (
        urdf_text(j2_type="floating"),
        "urdf",
        "only revolute (with limits) and prismatic",
    ),
    "negative link mass": (
        urdf_text(_inertial(mass="-1.0")),
        "urdf",
        "link 'l2' <inertial> in mini.urdf: mass must be >= 0",
    ),
    "link inertia not PSD": (
        urdf_text(_inertial(izz="-0.01")),
        "urdf",
        "joint 'j2' in mini.urdf: inertia is not positive semi-definite",
    ),
    "link inertia not PSD (product)": (
        urdf_text(_inertial(ixy="0.05")),
        "urdf",
        "inertia is not positive semi-definite",
    ),
    # URDF's lower and upper default to 0: a joint that cannot move, which must not pass.
    "URDF limits missing": (
        urdf_text(j2_limit='<limit effort="10" velocity="1"/>'),
        "urdf",
        "joint 'j2' in mini.urdf has limits [0.0, 0.0]",
    ),
    "URDF limits inverted": (
        urdf_text(j2_limit='<limit lower="1" upper="-1" effort="10" velocity="1"/>'),
        "urdf",
        "joint 'j2' in mini.urdf has limits [1.0, -1.0]",
    ),
    "URDF prismatic limits inverted": (
        urdf_text(
            j2_type="prismatic",
            j2_limit='<limit lower="0.2" upper="0.1" effort="10" velocity="1"/>',
        ),
        "urdf",
        "joint 'j2' in mini.urdf has limits [0.2, 0.1]",
    ),
    "negative URDF damping": (
        urdf_text(j1_dynamics='<dynamics damping="-0.1"/>'),
        "urdf",
        "joint 'j1' in mini.urdf: <dynamics damping> must be >= 0",
    ),
    "negative URDF friction": (
        urdf_text(j1_dynamics='<dynamics friction="-0.1"/>'),
        "urdf",
        "joint 'j1' in mini.urdf: <dynamics friction> must be >= 0",
    ),
    "URDF effort zero": (
        urdf_text(j2_limit='<limit lower="-2" upper="2" effort="0" velocity="1"/>'),
        "urdf",
        "joint 'j2' in mini.urdf has <limit effort> 0.0",
    ),
    "link inertia violates the triangle inequality": (
        urdf_text(_inertial(ixx="0.01", iyy="0.01", izz="0.05")),
        "urdf",
        "triangle inequality",
    ),
}


@pytest.mark.parametrize(
    "text, field, problem", list(URDF_FILE_CASES.values()), ids=list(URDF_FILE_CASES)
)
def test_urdf_file_error(tmp_path, text, field, problem):
    (tmp_path / "mini.urdf").write_text(text)
    expect_error(write(tmp_path, URDF_BASE), field, problem)


def test_urdf_waiver_accepts_only_the_triangle_inequality(tmp_path):
    (tmp_path / "mini.urdf").write_text(urdf_text(_inertial(ixx="0.01", iyy="0.01", izz="0.05")))
    waived = edited(URDF_BASE, ((J, 1, "non_physical_inertia"), True))
    arm = load_arm(write(tmp_path, waived))
    assert np.allclose(arm.joints[1].link.inertia, np.diag([0.01, 0.01, 0.05]))
    # the waiver on the other joint does not cover link 2
    expect_error(
        write(tmp_path, edited(URDF_BASE, ((J, 0, "non_physical_inertia"), True))),
        "urdf",
        "triangle inequality",
    )
    # and it never covers a tensor that is not positive semi-definite
    (tmp_path / "mini.urdf").write_text(urdf_text(_inertial(izz="-0.01")))
    expect_error(write(tmp_path, waived), "urdf", "not positive semi-definite")
    # nor a waiver that is not a bool
    expect_error(
        write(tmp_path, edited(URDF_BASE, ((J, 1, "non_physical_inertia"), "yes"))),
        "joints[1].non_physical_inertia",
        "expected true or false",
    )


def test_urdf_missing_limits_can_be_given_in_the_arm_file(tmp_path):
    (tmp_path / "mini.urdf").write_text(urdf_text(j2_limit='<limit effort="10" velocity="1"/>'))
    arm = load_arm(write(tmp_path, edited(URDF_BASE, ((J, 1, "limits"), [-45, 45]))))
    assert (arm.joints[1].lower, arm.joints[1].upper) == pytest.approx((-math.pi / 4, math.pi / 4))


def test_urdf_velocity_from_the_limit_and_overridden_by_an_entry(tmp_path):
    """<limit velocity> (rad/s) is the speed limit; a [[joints]] entry's velocity (deg/s for a
    revolute joint) replaces it; a written 0 is refused unless an entry gives one; a continuous
    joint without <limit> has none (inf)."""
    (tmp_path / "mini.urdf").write_text(
        urdf_text(j2_limit='<limit lower="-2" upper="2" effort="10" velocity="0"/>')
    )
    expect_error(write(tmp_path, URDF_BASE), "urdf", "<limit velocity> 0.0 (must be positive)")
    arm = load_arm(write(tmp_path, edited(URDF_BASE, ((J, 1, "velocity"), 90))))
    assert [j.velocity for j in arm.joints] == [1.0, math.pi / 2]  # j1 from <limit velocity="1">
    (tmp_path / "mini.urdf").write_text(urdf_text(j2_type="continuous"))
    arm = load_arm(
        write(
            tmp_path,
            edited(URDF_BASE, ((J, 1, "limits"), [-90, 90]), ((J, 1, "effort"), 5.0)),
        )
    )
    assert [j.velocity for j in arm.joints] == [1.0, math.inf]


def test_urdf_effort_from_the_limit_and_overridden_by_an_entry(tmp_path):
    (tmp_path / "mini.urdf").write_text(
        urdf_text(j2_limit='<limit lower="-2" upper="2" effort="0" velocity="1"/>')
    )
    # effort 0 in the URDF is refused unless the entry gives one
    arm = load_arm(write(tmp_path, edited(URDF_BASE, ((J, 1, "effort"), 40.0))))
    assert [j.effort for j in arm.joints] == [10.0, 40.0]  # j1 from <limit effort="10">
    arm = load_arm(
        write(tmp_path, edited(URDF_BASE, ((J, 0, "effort"), 5.5), ((J, 1, "effort"), 40.0)))
    )
    assert [j.effort for j in arm.joints] == [5.5, 40.0]
