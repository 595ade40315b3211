"""URDF arms with any joint axis, and what a URDF parse would let through silently.

The description reads URDF files in pure Python (``description.urdf_xml`` and ``urdf``). Its
arm is checked here against Pinocchio's own URDF parser, the independent reference: joint by
joint to 1e-12 (placements, axes, masses, centres of mass, inertias, limits, drive) on every
URDF arm the repository uses and on six-joint arms with every kind of axis (Pinocchio makes a
+x, +y or +z axis its aligned joint types and any other axis, negative, tilted or not unit, its
unaligned ones) and a branch locked at zero; and the symbolic model built on it against
Pinocchio's model of the same file (fk, Jacobian, D, E).

``<mimic>`` is ignored by Pinocchio's parser and an unreadable ``<inertial>`` made a massless
link there with only a message on stderr: both are read from the XML and refused, naming the
joint or the link.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from tomli_w import dumps as to_toml

from generator.description.arm import load_arm
from generator.description.fields import DescriptionError
from generator.model.symbolic_arm import ArmModelOptions, SymbolicArm

# Six joints: (type, axis, origin xyz, origin rpy). The default arm has aligned axes only.
BASE_JOINTS = [
    ("revolute", "0 0 1", "0 0 0.3", "0 0 0"),
    ("revolute", "0 1 0", "0.05 0 0.1", "0.1 0 0"),
    ("revolute", "0 1 0", "0 0.02 0.4", "0 -0.2 0"),
    ("revolute", "1 0 0", "0.1 0 0.3", "0 0 0.3"),
    ("revolute", "0 0 1", "0.2 0 0", "0.4 0.1 0"),
    ("revolute", "1 0 0", "0 0 0.1", "0 0 0"),
]

VARIANTS = {
    "aligned": {},
    "negative z": {0: ("revolute", "0 0 -1")},
    "negative y": {2: ("revolute", "0 -1 0")},
    "tilted": {3: ("revolute", "0.6 0 0.8")},
    "tilted, not unit": {4: ("revolute", "0 3 4")},
    "negative prismatic": {1: ("prismatic", "-1 0 0")},
    "tilted prismatic": {5: ("prismatic", "0.48 0.6 -0.64")},
    "all at once": {
        0: ("revolute", "0 0 -1"),
        1: ("prismatic", "-1 0 0"),
        2: ("revolute", "0 -1 0"),
        3: ("revolute", "0.6 0 0.8"),
        4: ("revolute", "-1 0 0"),
        5: ("revolute", "0.2 -0.4 0.3"),
    },
}


def inertial(k: int, mass: str | None = None, ixx: str | None = None, xyz: str | None = None):
    """A plausible link: about 1-3 kg, a centre of mass off the joint axis, a rotated principal
    frame and non-zero products of inertia (all of which must reach the model)."""
    mass = mass if mass is not None else f"{3.0 - 0.4 * k:.2f}"
    ixx = ixx if ixx is not None else f"{0.03 + 0.002 * k}"
    xyz = xyz if xyz is not None else f"0.02 {-0.01 * k} 0.12"
    return (
        f'<inertial><origin xyz="{xyz}" rpy="0.1 {0.05 * k} -0.2"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="0.001" ixz="-0.002" iyy="0.04" iyz="0.0015" izz="0.02"/>'
        "</inertial>"
    )


def arm_urdf(changes=None, link_inertial=None, joint_extra=None, branch: str = "") -> str:
    """world -j1- l1 -j2- ... -j6- l6 -(fixed)- tip; ``changes`` maps a joint index to
    (type, axis), ``link_inertial`` a link index to its <inertial> text, ``joint_extra`` a joint
    index to extra XML inside the <joint>."""
    changes, link_inertial, joint_extra = changes or {}, link_inertial or {}, joint_extra or {}
    parts = ['<?xml version="1.0"?>', '<robot name="six">', '  <link name="world"/>']
    parent = "world"
    for k, (jtype, axis, xyz, rpy) in enumerate(BASE_JOINTS):
        jtype, axis = changes.get(k, (jtype, axis))
        lo, hi = ("-0.3", "0.4") if jtype == "prismatic" else ("-2.5", "2.5")
        bounds = "" if jtype == "continuous" else f'lower="{lo}" upper="{hi}" '
        limit = f'<limit {bounds}effort="50" velocity="2"/>'
        parts += [
            f'  <joint name="j{k + 1}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="l{k + 1}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            f"{limit}{joint_extra.get(k, '')}</joint>",
            f'  <link name="l{k + 1}">{link_inertial.get(k, inertial(k))}</link>',
        ]
        parent = f"l{k + 1}"
    parts += [
        '  <joint name="tip_joint" type="fixed"><parent link="l6"/><child link="tip"/>'
        '<origin xyz="0 0.03 0.15" rpy="0.2 0 0.1"/></joint>',
        '  <link name="tip"/>',
        branch,
        "</robot>",
    ]
    return "\n".join(parts) + "\n"


def write_arm(tmp_path, urdf_text: str, joints=None):
    (tmp_path / "arm.urdf").write_text(urdf_text)
    data = {"name": "six", "convention": "urdf", "urdf": "arm.urdf", "tip_link": "tip"}
    if joints:
        data["joints"] = joints
    path = tmp_path / "arm.toml"
    path.write_text(to_toml(data))
    return path


def pin_q(model: pin.Model, theta: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration for joint values theta (cos, sin for a continuous joint)."""
    q = []
    for j in range(1, model.njoints):
        t = theta[model.joints[j].idx_v]
        q += [math.cos(t), math.sin(t)] if model.joints[j].nq == 2 else [t]
    return np.array(q)


def compare_with_pinocchio(path, urdf_path, samples: int = 5) -> None:
    """fk, jacobian, mass matrix and bias of the description's symbolic model against
    Pinocchio's model of the same URDF file, at random joint values within the limits.

    1e-10: both sides evaluate the same rigid-body quantities in double precision by different
    algorithms (recursive Newton-Euler with CSE against CRBA / RNEA); the entries are O(1)-O(100)
    and round-off stays near 1e-13, while any wrong axis, sign or frame is off by O(0.1)."""
    arm = load_arm(path)
    sym = SymbolicArm(arm, ArmModelOptions(rotors=False, friction="none"))
    model = pin.buildModelFromUrdf(str(urdf_path))
    data = model.createData()
    fid = model.getFrameId("tip", pin.FrameType.BODY)
    assert model.nv == arm.n == 6
    rng = np.random.default_rng(13)
    lo, hi = np.maximum(arm.lower, -2.5), np.minimum(arm.upper, 2.5)
    for _ in range(samples):
        theta = rng.uniform(lo, hi)
        qd = rng.uniform(-1.5, 1.5, arm.n)
        q = pin_q(model, theta)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        t_ref = data.oMf[fid].homogeneous
        j_ref = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        m_ref = pin.crba(model, data, q)
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        e_ref = pin.nonLinearEffects(model, data, q, qd)
        np.testing.assert_allclose(np.array(sym.fk(theta)), t_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(np.array(sym.jacobian(theta)), j_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(np.array(sym.mass_matrix(theta)), m_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(np.array(sym.bias(theta, qd)).ravel(), e_ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize("variant", list(VARIANTS), ids=list(VARIANTS))
def test_any_axis_matches_pinocchio(tmp_path, variant):
    changes = VARIANTS[variant]
    path = write_arm(tmp_path, arm_urdf(changes))
    arm = load_arm(path)
    for k, (jtype, axis) in changes.items():
        joint = arm.joints[k]
        a = np.array(axis.split(), dtype=float)
        assert joint.kind == jtype
        np.testing.assert_allclose(joint.axis, a / np.linalg.norm(a), rtol=0, atol=1e-15)
        assert np.linalg.norm(joint.axis) == pytest.approx(1.0, abs=1e-15)
    # URDF limits are read for every kind (m for the prismatic one, rad otherwise)
    assert [j.upper for j in arm.joints] == [
        0.4 if changes.get(k, ("revolute",))[0] == "prismatic" else 2.5 for k in range(6)
    ]
    compare_with_pinocchio(path, tmp_path / "arm.urdf")


def test_negative_axis_is_exact(tmp_path):
    """A negative unit axis stays exactly -1 (the symbolic model folds the zeros away)."""
    arm = load_arm(write_arm(tmp_path, arm_urdf(VARIANTS["negative z"])))
    assert arm.joints[0].axis.tolist() == [0.0, 0.0, -1.0]


def test_continuous_joint_needs_and_takes_limits(tmp_path):
    """A continuous joint (Pinocchio's unbounded types, two configuration entries) is refused
    without limits, and is a revolute joint once its [[joints]] entry gives them; with any
    axis."""
    changes = {2: ("continuous", "0 -1 0"), 4: ("continuous", "0 0 1")}
    text = arm_urdf(changes)
    with pytest.raises(DescriptionError) as err:
        load_arm(write_arm(tmp_path, text))
    assert err.value.field == "urdf"
    assert "joint 'j3' in arm.urdf is continuous" in err.value.problem
    assert "give it limits in its [[joints]] entry" in err.value.problem
    limits = [{"name": "j3", "limits": [-170, 170]}, {"name": "j5", "limits": [-120, 120]}]
    path = write_arm(tmp_path, text, limits)
    arm = load_arm(path)
    assert arm.joints[2].kind == "revolute" and arm.joints[2].axis.tolist() == [0, -1, 0]
    assert arm.joints[4].upper == pytest.approx(math.radians(120))
    compare_with_pinocchio(path, tmp_path / "arm.urdf", samples=2)


def expect_error(path, *fragments: str) -> DescriptionError:
    with pytest.raises(DescriptionError) as err:
        load_arm(path)
    e = err.value
    assert e.file.endswith("arm.toml") and e.field == "urdf", str(e)
    for fragment in fragments:
        assert fragment in e.problem, str(e)
    return e


def test_mimic_on_the_chain_is_refused(tmp_path):
    text = arm_urdf(joint_extra={3: '<mimic joint="j3" multiplier="1" offset="0"/>'})
    expect_error(
        write_arm(tmp_path, text),
        "joint 'j4' in arm.urdf has <mimic joint='j3'>",
        "mimic joints are not supported",
        "remove the <mimic>",
    )


BRANCH = """  <joint name="finger" type="revolute"><parent link="l6"/><child link="finger_link"/>
    <origin xyz="0 0.05 0.1"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>{mimic}</joint>
  <link name="finger_link">{inertial}</link>"""


def test_mimic_off_the_chain(tmp_path):
    """A branch joint locked at zero that would follow a chain joint is refused; one that mimics
    another off-chain joint, or none, is locked as before."""
    mimic = '<mimic joint="j6" multiplier="-1"/>'
    branch = BRANCH.format(mimic=mimic, inertial=inertial(1))
    expect_error(
        write_arm(tmp_path, arm_urdf(branch=branch)), "joint 'finger' in arm.urdf mimics", "'j6'"
    )
    plain = BRANCH.format(mimic="", inertial=inertial(1))
    assert load_arm(write_arm(tmp_path, arm_urdf(branch=plain))).n == 6


def test_mimic_not_moved_by_the_arm_is_no_concern(tmp_path):
    """A mimic joint hung off the URDF root does not move with the arm: no part of it."""
    off = BRANCH.replace('parent link="l6"', 'parent link="world"').format(
        mimic='<mimic joint="j1"/>', inertial=inertial(1)
    )
    assert load_arm(write_arm(tmp_path, arm_urdf(branch=off))).n == 6


INERTIAL_CASES = {
    "NaN mass": (dict(mass="nan"), "mass 'nan' is not finite"),
    "infinite mass": (dict(mass="inf"), "mass 'inf' is not finite"),
    "negative mass": (dict(mass="-1.5"), "mass must be >= 0, got -1.5"),
    "unparsable mass": (dict(mass="abc"), "mass 'abc' is not a number"),
    "unparsable inertia": (dict(ixx="0.0x3"), "<inertia ixx> '0.0x3' is not a number"),
    "NaN inertia": (dict(ixx="NaN"), "<inertia ixx> 'NaN' is not finite"),
    "unparsable origin": (dict(xyz="0 a 0"), "<origin xyz> '0 a 0' is not 3 numbers"),
    "short origin": (dict(xyz="0 0"), "<origin xyz> '0 0' is not 3 numbers"),
}


@pytest.mark.parametrize("kwargs, problem", list(INERTIAL_CASES.values()), ids=list(INERTIAL_CASES))
def test_bad_inertial_is_refused_naming_the_link(tmp_path, kwargs, problem):
    text = arm_urdf(link_inertial={2: inertial(2, **kwargs)})
    expect_error(write_arm(tmp_path, text), "link 'l3' <inertial> in arm.urdf: " + problem)


def test_incomplete_inertial_is_refused(tmp_path):
    no_tensor = '<inertial><mass value="1"/></inertial>'
    expect_error(
        write_arm(tmp_path, arm_urdf(link_inertial={4: no_tensor})),
        "link 'l5' <inertial> in arm.urdf: <inertia> is missing",
    )
    no_ixz = inertial(4).replace('ixz="-0.002" ', "")
    expect_error(
        write_arm(tmp_path, arm_urdf(link_inertial={4: no_ixz})),
        "link 'l5' <inertial> in arm.urdf: <inertia ixz> is missing",
    )


def test_bad_inertial_on_a_locked_branch_is_refused(tmp_path):
    """A locked branch's inertia is merged into the chain: it must be readable too."""
    branch = BRANCH.format(mimic="", inertial=inertial(1, mass="nan"))
    expect_error(
        write_arm(tmp_path, arm_urdf(branch=branch)),
        "link 'finger_link' <inertial> in arm.urdf: mass 'nan' is not finite",
    )


def test_missing_inertial_is_a_massless_link(tmp_path):
    arm = load_arm(write_arm(tmp_path, arm_urdf(link_inertial={5: ""})))
    assert arm.joints[5].link.mass == 0.0
    assert arm.joints[4].link.mass == pytest.approx(1.4)


# --------------------------------------------------------------------------------------------
# The pure-Python reader against Pinocchio's own URDF parser


def pinocchio_chain(urdf: Path, tip: str, base: str | None) -> tuple[list[dict], np.ndarray]:
    """What Pinocchio makes of the chain from the root (or ``base``) to ``tip``: its URDF
    parser's model with every joint off the chain locked at zero (``buildReducedModel``, which
    merges their links' inertias); per joint its placement, unit axis (from the motion subspace,
    whatever joint type the parser chose), inertia, limits and drive; and the tip's pose."""
    full = pin.buildModelFromUrdf(str(urdf))
    tip_frame = full.frames[full.getFrameId(tip, pin.FrameType.BODY)]
    chain, jid = [], tip_frame.parentJoint
    while jid != 0:
        chain.append(jid)
        jid = full.parents[jid]
    locked = [j for j in range(1, full.njoints) if j not in chain]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    root_base = np.eye(4)
    if base is not None:
        root_base = full.frames[full.getFrameId(base, pin.FrameType.BODY)].placement.homogeneous
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    joints = []
    for j in range(1, model.njoints):
        jm, v = model.joints[j], model.joints[j].idx_v
        s = np.asarray(pin.getJointJacobian(model, data, j, pin.LOCAL)).reshape(6, model.nv)[:, v]
        revolute = np.linalg.norm(s[3:]) > 0
        axis = s[3:] if revolute else s[:3]
        placement = model.jointPlacements[j].homogeneous
        if j == 1:
            placement = np.linalg.inv(root_base) @ placement
        inertia = model.inertias[j]
        joints.append(
            dict(
                name=model.names[j],
                kind="revolute" if revolute else "prismatic",
                placement=placement,
                axis=axis / np.linalg.norm(axis),
                mass=inertia.mass,
                com=np.array(inertia.lever),
                inertia=np.array(inertia.inertia),
                limits=None
                if jm.nq == 2
                else (model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]),
                effort=model.effortLimit[v],
                velocity=model.velocityLimit[v],
                viscous=model.damping[v],
                coulomb=model.friction[v],
                armature=model.armature[v],
            )
        )
    hand = model.frames[model.getFrameId(tip, pin.FrameType.BODY)].placement.homogeneous
    return joints, hand


REPO = Path(__file__).resolve().parents[1]
URDF_ARMS = {
    "panda": REPO / "generator" / "presets" / "arms" / "panda.toml",
    "ur5": REPO / "examples" / "arms" / "ur5.toml",
    "ur10": REPO / "examples" / "arms" / "ur10.toml",
    "jaco2": REPO / "examples" / "arms" / "jaco2.toml",
    "xarm7": REPO / "examples" / "arms" / "xarm7.toml",
    "mini": REPO / "tests" / "bad_inputs" / "urdf" / "ok_mini.toml",
}
"""Every URDF arm the repository uses (the preset, the example arms, the corpus's base); the
synthetic six-joint arms are below."""


def bare_arm(tmp_path: Path, source: Path):
    """The arm file with what the URDF gives alone (no tool, no configurations, of its [[joints]]
    entries only their limits, which a continuous joint needs), loaded; with its tip and base
    links and the joints whose limits it gives."""
    data = tomllib.loads(source.read_text())
    bare = {
        k: data[k] for k in ("name", "convention", "urdf", "base_link", "tip_link") if k in data
    }
    if not bare["urdf"].startswith("example-robot-data:"):
        bare["urdf"] = str(source.parent / bare["urdf"])
    limits = [
        {"name": e["name"], "limits": e["limits"]} for e in data.get("joints", []) if "limits" in e
    ]
    if limits:
        bare["joints"] = limits
    path = tmp_path / "bare.toml"
    path.write_text(to_toml(bare))
    return load_arm(path), bare["tip_link"], bare.get("base_link"), {e["name"] for e in limits}


def assert_same_as_pinocchio(arm, tip: str, base: str | None, own_limits=frozenset()) -> None:
    """Joint by joint, the loaded arm is Pinocchio's to 1e-12 (placements, axes, masses,
    centres of mass, inertias, limits but ``own_limits``', effort, velocity, damping, friction,
    armature), and so is the hand.

    1e-12: both sides compute the same products and sums of the file's numbers in double
    precision (round-off ~1e-16 on O(1) entries); a misread origin, axis, merged link or limit
    is off by far more."""
    ref, hand = pinocchio_chain(Path(arm.urdf_path), tip, base)
    assert [j.name for j in arm.joints] == [j["name"] for j in ref]
    close = dict(rtol=0, atol=1e-12)
    for ours, theirs in zip(arm.joints, ref, strict=True):
        name = ours.name
        assert ours.kind == theirs["kind"], name
        np.testing.assert_allclose(ours.placement, theirs["placement"], **close, err_msg=name)
        np.testing.assert_allclose(ours.axis, theirs["axis"], **close, err_msg=name)
        assert ours.link.mass == pytest.approx(theirs["mass"], rel=0, abs=1e-12), name
        np.testing.assert_allclose(ours.link.com, theirs["com"], **close, err_msg=name)
        np.testing.assert_allclose(ours.link.inertia, theirs["inertia"], **close, err_msg=name)
        if name not in own_limits:
            assert (ours.lower, ours.upper) == theirs["limits"], name
        for key in ("effort", "velocity", "viscous", "armature"):
            assert getattr(ours, key) == theirs[key], (name, key)
        assert ours.coulomb == (theirs["coulomb"], -theirs["coulomb"]), name
    np.testing.assert_allclose(arm.tool, hand, **close)


@pytest.mark.parametrize("name", list(URDF_ARMS), ids=list(URDF_ARMS))
def test_reader_agrees_with_pinocchio_on_the_repository_arms(tmp_path, name):
    arm, tip, base, own_limits = bare_arm(tmp_path, URDF_ARMS[name])
    assert_same_as_pinocchio(arm, tip, base, own_limits)


@pytest.mark.parametrize("variant", list(VARIANTS), ids=list(VARIANTS))
def test_reader_agrees_with_pinocchio_on_any_axis_and_a_locked_branch(tmp_path, variant):
    """The six-joint arms of every axis variant, with a branch off link 6 locked at zero (its
    link's inertia merged into link 6) and a fixed tip."""
    branch = BRANCH.format(mimic="", inertial=inertial(1))
    arm = load_arm(write_arm(tmp_path, arm_urdf(VARIANTS[variant], branch=branch)))
    assert_same_as_pinocchio(arm, "tip", None)
