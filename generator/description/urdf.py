"""URDF arms: the chain from the URDF's root (or ``base_link``) to ``tip_link``, in pure Python.

The file is read by ``urdf_xml`` (its tree, joints and inertials, as the format defines them);
here the chain is built as Pinocchio's parser and ``buildReducedModel`` build it, so that the
arm is the one Pinocchio would make of the file (``tests/test_urdf.py`` checks it against
Pinocchio's own parser): fixed joints merge their child links into the moving link above them,
every joint off the base-to-tip chain is locked at zero with its links merged the same way, and
each chain joint's placement is the product of the origins since the previous chain joint. What
such a parse would let through silently is refused here, naming the joint or link: a
``<mimic>`` that matters to the arm, a zero axis, a joint type other than revolute and prismatic
(a continuous joint is revolute once its [[joints]] entry gives limits), and implausible or
non-physical numbers. Reading a URDF needs no Pinocchio; an ``example-robot-data:`` file needs
the example-robot-data package (the ``[robots]`` extra).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from ..extras import missing_line
from . import spatial
from .chain import Inertial, Joint
from .fields import Reader, beyond, check_inertia
from .urdf_xml import ZERO, Inertia, UrdfJoint, UrdfTree, link_inertia, read_tree

ROBOTS = "example-robot-data:"
"""The prefix of an arm file's ``urdf`` key that names a file of example-robot-data."""


def _resolve_urdf(r: Reader, spec: str, base_dir: Path) -> Path:
    if spec.startswith(ROBOTS):
        root = example_robot_data_root()
        if root is None:
            raise r.fail("urdf", missing_line(repr(spec), "robots", "example-robot-data"))
        p = root / spec.removeprefix(ROBOTS)
    else:
        p = (base_dir / spec) if not Path(spec).is_absolute() else Path(spec)
    if not p.is_file():
        raise r.fail("urdf", f"URDF file {str(p)!r} not found")
    return p


def example_robot_data_root() -> Path | None:
    """example-robot-data's ``robots`` folder (the pip package puts it under ``cmeel.prefix``
    in site-packages; it has no Python module to find it by), or None when it is not there."""
    for entry in sys.path:
        cand = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if cand.is_dir():
            return cand
    return None


def urdf_joints(r: Reader, data: dict, base_dir: Path, tool: np.ndarray, overrides: dict):
    """The chain from the URDF's root (or ``base_link``) to ``tip_link`` and the hand frame.

    ``overrides`` maps joint names to what the arm file's [[joints]] entries replace (read by
    ``arm``); entries left over name no joint of the chain and are an error.

    Long because it walks the chain once, validating each joint and link where it is read so that an
    error names the joint; the checks belong to the walk."""
    for key in ("urdf", "tip_link"):
        if key not in data:
            raise r.fail(key, 'missing required key (convention = "urdf")')
    path = _resolve_urdf(r, r.string(data["urdf"], "urdf"), base_dir)
    tip = r.string(data["tip_link"], "tip_link")
    tree = read_tree(r, path)
    # Links only: a URDF may name a joint like a link, and a joint frame is not the link's frame.
    if tip not in tree.links:
        raise r.fail("tip_link", f"no link {tip!r} in {path.name}")
    chain = [j for j in tree.path(tip) if j.type != "fixed"]
    if not chain:
        raise r.fail("tip_link", f"{tip!r} is fixed to the URDF root: no joint moves it")
    names = [j.name for j in chain]
    bodies = _bodies(tree, set(names))
    base = data.get("base_link")
    root_base = np.eye(4)  # the arm base (base_link) in the URDF root frame
    if base is not None:
        r.string(base, "base_link")
        if base not in tree.links or bodies[base][0] is not None:
            raise r.fail("base_link", f"{base!r} is not a link fixed to the URDF root")
        root_base = bodies[base][1]
    _check_urdf_xml(r, tree, set(names), tip, bodies)
    inertias = _merged_inertias(r, tree, bodies)
    joints = []
    for k, joint in enumerate(chain):
        name, what = joint.name, f"joint {joint.name!r} in {path.name}"
        ov = overrides.pop(name, {})
        kind, axis = _urdf_axis(r, joint, what, ov)
        inertia = inertias.get(name, ZERO)
        _check_urdf_inertia(
            r,
            inertia,
            f"the link moved by joint {name!r} in {path.name}",
            triangle=not ov.get("non_physical_inertia", False),
        )
        # The origins since the previous chain joint (the URDF root for the first).
        placement = bodies[joint.parent][1] @ joint.origin
        if k == 0:
            # Joint placements are in the URDF root frame; the arm's base is base_link.
            placement = spatial.inverse_transform(root_base) @ placement
        limit = joint.limit
        lo, hi = (limit.lower, limit.upper) if limit is not None else (0.0, 0.0)
        if "limits" in ov:
            lo, hi = ov["limits"]
            for i, v in enumerate((lo, hi)):  # written in deg (revolute) or m (prismatic)
                problem = beyond("angle" if kind == "revolute" else "length", v)
                if problem:
                    raise r.fail(f"{ov['limits_field']}[{i}]", problem)
            if kind == "revolute":
                lo, hi = math.radians(lo), math.radians(hi)
        elif not lo < hi:
            # URDF defaults a missing lower/upper to 0: a joint that could not move.
            raise r.fail(
                "urdf",
                f"{what} has limits [{lo}, {hi}] (lower must be below upper); give limits in its "
                "[[joints]] entry",
            )
        if "effort" in ov:
            effort = ov["effort"]
        else:
            # <limit effort> is required by the URDF format (a continuous joint without <limit>
            # has none: inf); 0, a negative value or inf cannot be a torque limit.
            effort = limit.effort if limit is not None else math.inf
            if not (math.isfinite(effort) and effort > 0):
                raise r.fail(
                    "urdf",
                    f"{what} has <limit effort> {effort} (must be positive and finite); give "
                    "effort in its [[joints]] entry",
                )
        if "limits" not in ov:  # rad or m, from the URDF
            for label, v in (("lower limit", lo), ("upper limit", hi)):
                _plausible(r, what, "joint_limit" if kind == "revolute" else "length", v, label)
        _plausible(r, what, "effort", effort, "effort")
        _plausible(r, what, "length", float(np.abs(placement[:3, 3]).max()), "origin coordinate")
        velocity = _urdf_velocity(r, joint, kind, what, ov)
        drive = _urdf_drive(r, joint, what)
        drive.update(ov.get("drive", {}))
        joints.append(
            Joint(
                name=name,
                kind=kind,
                placement=spatial._snap(placement),
                axis=axis,
                link=Inertial(mass=float(inertia.mass), com=inertia.lever, inertia=inertia.inertia),
                lower=lo,
                upper=hi,
                effort=effort,
                velocity=velocity,
                **drive,
            )
        )
    if overrides:
        raise r.fail("joints", f"no joint named {sorted(overrides)} on the chain to {tip!r}")
    hand = spatial._snap(bodies[tip][1]) @ tool
    _plausible(
        r, f"link {tip!r} in {path.name}", "length", float(np.abs(hand[:3, 3]).max()), "offset"
    )
    return joints, hand


def _bodies(tree: UrdfTree, chain: set[str]) -> dict[str, tuple[str | None, np.ndarray]]:
    """Link -> (the chain joint that moves it, None for the links fixed to the root; the link's
    pose in that joint's frame, in the root's for those), every joint off the chain at zero."""
    bodies: dict = {tree.root: (None, np.eye(4))}
    children: dict = {}
    for joint in tree.joints:
        children.setdefault(joint.parent, []).append(joint)
    todo = [tree.root]
    while todo:
        link = todo.pop()
        owner, pose = bodies[link]
        for joint in children.get(link, []):
            if joint.name in chain:  # the child link's frame is the joint frame
                bodies[joint.child] = (joint.name, np.eye(4))
            else:  # fixed, or locked at zero, where every joint type is its origin alone
                bodies[joint.child] = (owner, pose @ joint.origin)
            todo.append(joint.child)
    return bodies


def _merged_inertias(r: Reader, tree: UrdfTree, bodies: dict) -> dict[str, Inertia]:
    """Chain joint -> the inertia of every link it moves rigidly, in its frame (Pinocchio's
    inertia of that joint once the fixed joints are merged and the others locked)."""
    merged: dict = {}
    for name, element in tree.links.items():
        owner, pose = bodies[name]
        if owner is not None:
            part = link_inertia(r, element, tree.file).placed(pose)
            merged[owner] = merged.get(owner, ZERO) + part
    return merged


def _urdf_velocity(r: Reader, joint: UrdfJoint, kind: str, what: str, ov: dict) -> float:
    """The joint speed limit (rad/s, m/s): the [[joints]] entry's ``velocity`` (deg/s for a
    revolute joint), else the URDF's <limit velocity>. The URDF format requires that attribute
    in every <limit>; only a continuous joint without <limit> has none (inf: no limit given).
    A written 0, or a negative value, cannot be a speed limit and is refused."""
    revolute = kind == "revolute"
    bound = "angular_speed" if revolute else "linear_speed"  # deg/s or m/s
    if "velocity" in ov:
        problem = beyond(bound, ov["velocity"])
        if problem:
            raise r.fail(ov["velocity_field"], problem)
        return math.radians(ov["velocity"]) if revolute else ov["velocity"]
    velocity = joint.limit.velocity if joint.limit is not None else math.inf
    if not velocity > 0:
        raise r.fail(
            "urdf",
            f"{what} has <limit velocity> {velocity} (must be positive); give velocity in its "
            "[[joints]] entry",
        )
    if math.isfinite(velocity):  # inf: a continuous joint without <limit>, no limit given
        _plausible(r, what, bound, math.degrees(velocity) if revolute else velocity, "velocity")
    return velocity


def _urdf_drive(r: Reader, joint: UrdfJoint, what: str) -> dict:
    """<dynamics damping friction> as viscous and symmetric Coulomb friction (joint side); the
    URDF has no armature; negative values are refused."""
    for key, value in (("damping", joint.damping), ("friction", joint.friction)):
        if not value >= 0:
            raise r.fail("urdf", f"{what}: <dynamics {key}> must be >= 0, got {value}")
        _plausible(r, what, "friction", value, f"<dynamics {key}>")
    return dict(
        armature=0.0, viscous=joint.damping, coulomb=(joint.friction, 0.0 - joint.friction)
    )  # 0.0 - 0.0 is +0.0, not -0.0


def _plausible(r: Reader, what: str, kind: str, value: float, label: str) -> None:
    """The bound a TOML field of this kind gets (fields.PLAUSIBLE), for a value from the URDF."""
    problem = beyond(kind, value)
    if problem:
        raise r.fail("urdf", f"{what}: {label} {problem}")


def _check_urdf_inertia(r: Reader, inertia: Inertia, what: str, triangle: bool) -> None:
    """The checks a DH row's inertial gets, for a (merged) URDF link: the format states none,
    so a negative mass or a non-physical tensor would otherwise pass silently."""
    mass = float(inertia.mass)
    if not mass >= 0:
        raise r.fail("urdf", f"{what}: mass must be >= 0, got {mass}")
    _plausible(r, what, "mass", mass, "mass")
    _plausible(r, what, "length", float(np.abs(inertia.lever).max()), "centre of mass coordinate")
    _plausible(r, what, "inertia", float(np.abs(inertia.inertia).max()), "inertia entry")
    check_inertia(
        inertia.inertia, lambda problem: r.fail("urdf", f"{what}: {problem}"), triangle=triangle
    )


def _urdf_axis(r: Reader, joint: UrdfJoint, what: str, ov: dict) -> tuple[str, np.ndarray]:
    """Kind and unit axis (in the joint frame) of a chain joint. Pinocchio makes +x, +y, +z axes
    its aligned joint types and any other its unaligned ones, with the axis normalised: the same
    unit axis either way. A continuous joint is revolute once its [[joints]] entry gives
    limits."""
    if joint.type in ("revolute", "prismatic") or (joint.type == "continuous" and "limits" in ov):
        kind = "prismatic" if joint.type == "prismatic" else "revolute"
        return kind, spatial._snap(joint.axis / np.linalg.norm(joint.axis))
    if joint.type == "continuous":
        raise r.fail(
            "urdf",
            f"{what} is continuous; only revolute (with limits) and prismatic joints are "
            "supported: give it limits in its [[joints]] entry",
        )
    raise r.fail(
        "urdf",
        f"{what} is {joint.type}; only revolute (with limits) and prismatic joints are supported "
        "(a continuous joint needs limits in its [[joints]] entry)",
    )


def _check_urdf_xml(r: Reader, tree: UrdfTree, chain: set[str], tip: str, bodies: dict) -> None:
    """What a parse passes silently, from the URDF itself: a ``<mimic>`` on a joint of the chain
    (or on one whose motion would follow a chain joint), a zero axis on the chain (it becomes a
    joint that cannot move) and an origin rpy beyond the plausible angle on the way to the tip
    or on a link the chain moves. A link with no ``<inertial>`` is massless by the URDF format,
    and allowed."""
    on_path = {j.name for j in tree.path(tip)}
    for joint in tree.joints:
        name, file = joint.name, tree.file
        what = f"joint {name!r} in {file}"
        moved = bodies[joint.child][0] is not None
        # URDF writes unit axes; below 1e-6 no direction is left to normalise
        if name in chain and math.sqrt(float(joint.axis @ joint.axis)) < 1e-6:
            xyz = " ".join(f"{v:g}" for v in joint.axis)
            raise r.fail("urdf", f"{what}: <axis xyz> {xyz!r} is zero")
        if name in on_path or moved:
            for v in joint.rpy:
                _plausible(r, what, "angle", math.degrees(v), "<origin rpy>")
        leader = joint.mimic
        if leader is None:
            continue
        if name in chain:
            raise r.fail(
                "urdf",
                f"joint {name!r} in {file} has <mimic joint={leader!r}>: mimic joints are "
                "not supported (it would move as an independent joint); remove the <mimic> to "
                "make it one, or end the arm (tip_link) before it",
            )
        if leader in chain and moved:
            raise r.fail(
                "urdf",
                f"joint {name!r} in {file} mimics chain joint {leader!r}: mimic joints are "
                "not supported (off the chain it would be locked at zero); remove its <mimic> "
                "to accept that, or make it a fixed joint",
            )
