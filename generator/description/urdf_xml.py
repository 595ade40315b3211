"""A URDF file read as the format defines it, in pure Python (``xml.etree``): its tree of links
and joints, each joint's type, origin, axis, ``<limit>``, ``<dynamics>`` and ``<mimic>``, and a
link's ``<inertial>`` as the inertia Pinocchio's parser makes of it.

What urdfdom (the parser under Pinocchio's) refuses is refused here, in one line naming the
element and the file: a file that is not XML or not a ``<robot>``, a name given twice, a joint
whose ends are not links of the file, a link with two parent joints, a loop, other than one
root, an unknown joint type, a revolute or prismatic joint without ``<limit>``, a ``<limit>``
without effort or velocity, and a number that is not one (numbers must also be finite here,
where urdfdom reads no ``nan`` or ``inf``). Rotations follow urdfdom and Eigen to the last bits:
rpy to a normalised quaternion, the quaternion to a matrix. ``urdf`` builds the arm from this;
``tests/test_urdf.py`` checks the result against Pinocchio's own parser.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .fields import Reader, excerpt

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
"""The URDF joint types (urdfdom knows no others)."""


@dataclass(frozen=True)
class Limit:
    """A joint's ``<limit>``: lower and upper (rad or m; 0 when not written, as in the format),
    effort and velocity (required by the format)."""

    lower: float
    upper: float
    effort: float
    velocity: float


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` as written."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    """(4, 4) pose of the joint frame (= the child link's frame) in the parent link's frame."""
    rpy: tuple[float, float, float]
    """The origin's rpy as written (rad), for the plausibility bound."""
    axis: np.ndarray
    """(3,) as written, not normalised ((1, 0, 0) when absent, as in the format)."""
    limit: Limit | None
    damping: float
    friction: float
    mimic: str | None
    """The joint a ``<mimic>`` names, or None."""


@dataclass(frozen=True)
class Inertia:
    """A rigid body's inertia as Pinocchio holds one: mass, centre of mass, rotational inertia
    about the centre of mass, in some frame."""

    mass: float
    lever: np.ndarray
    inertia: np.ndarray

    def placed(self, pose: np.ndarray) -> Inertia:
        """The same body, seen from the frame in which ``pose`` places this one's frame."""
        rot = pose[:3, :3]
        return Inertia(self.mass, pose[:3, 3] + rot @ self.lever, rot @ self.inertia @ rot.T)

    def __add__(self, other: Inertia) -> Inertia:
        """The two bodies as one, as Pinocchio's ``Inertia +=`` sums them (a massless sum has its
        centre of mass at the origin)."""
        total = self.mass + other.mass
        inv = 1.0 / max(total, float(np.finfo(float).eps))
        ab = self.lever - other.lever
        lever = self.lever * (self.mass * inv) + (other.mass * inv) * other.lever
        shift = self.mass * other.mass * inv * (ab @ ab * np.eye(3) - np.outer(ab, ab))
        return Inertia(total, lever, self.inertia + other.inertia + shift)


ZERO = Inertia(0.0, np.zeros(3), np.zeros((3, 3)))


@dataclass(frozen=True)
class UrdfTree:
    """A URDF file's links (elements, by name) and joints, checked to form one tree."""

    file: str
    """The file's name, for messages."""
    links: dict[str, ET.Element]
    joints: tuple[UrdfJoint, ...]
    """In the file's order."""
    parent_joint: dict[str, UrdfJoint]
    """Link -> the joint it is the child of (every link but the root)."""
    root: str

    def path(self, link: str) -> list[UrdfJoint]:
        """The joints from the root to ``link``."""
        joints = []
        while link in self.parent_joint:
            joints.append(self.parent_joint[link])
            link = joints[-1].parent
        return joints[::-1]


def read_tree(r: Reader, path: Path) -> UrdfTree:
    """The URDF at ``path``: XML, the tree the format requires (unique names, both ends of every
    joint links of the file, one parent joint per link, one root) and every joint readable."""
    try:
        robot = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise r.fail("urdf", f"cannot read {path.name}: {exc}") from None
    if robot.tag != "robot":
        tag = robot.tag if len(robot.tag) <= 40 else robot.tag[:37] + "..."
        raise r.fail("urdf", f"cannot read {path.name}: its root element <{tag}> is not <robot>")
    file = path.name
    links = {e.get("name"): e for e in _unique(r, robot, "link", file)}
    joints = tuple(_joint(r, e, links, file) for e in _unique(r, robot, "joint", file))
    parent_joint: dict = {}  # child link -> joint
    for joint in joints:
        if joint.child in parent_joint:
            raise r.fail(
                "urdf",
                f"link {joint.child!r} in {file} is the child of joints "
                f"{parent_joint[joint.child].name!r} and {joint.name!r}: a kinematic loop; a URDF "
                "describes a tree (the system file closes the loops, through the grasps)",
            )
        parent_joint[joint.child] = joint
    for link in links:  # every way up must end at a root, not run in a circle
        seen = {link}
        while link in parent_joint:
            link = parent_joint[link].parent
            if link in seen:
                raise r.fail(
                    "urdf",
                    f"joint {parent_joint[link].name!r} in {file} closes a kinematic loop; a "
                    "URDF describes a tree (the system file closes the loops, through the grasps)",
                )
            seen.add(link)
    roots = sorted(set(links) - set(parent_joint))
    if len(roots) != 1:
        raise r.fail(
            "urdf",
            f"{file} has {len(roots)} root links {excerpt(roots)} (links without a parent "
            "joint); a URDF has exactly one",
        )
    return UrdfTree(file, links, joints, parent_joint, roots[0])


def _unique(r: Reader, robot: ET.Element, tag: str, file: str) -> list[ET.Element]:
    """The ``<tag>`` elements, each named and named once."""
    names: set = set()
    elements = robot.findall(tag)
    for element in elements:
        name = element.get("name")
        if name in names or name is None:
            raise r.fail("urdf", f"{file}: {tag} {name!r} is defined twice or unnamed")
        names.add(name)
    return elements


def _joint(r: Reader, e: ET.Element, links: dict, file: str) -> UrdfJoint:
    """One ``<joint>``, with what urdfdom requires of it."""
    name = e.get("name")
    what = f"joint {name!r} in {file}"
    ends = []
    for end in ("parent", "child"):
        element = e.find(end)
        link = element.get("link") if element is not None else None
        if link not in links:
            raise r.fail("urdf", f"{what}: {end} {link!r} is not a link of the file")
        ends.append(link)
    kind = e.get("type")
    if kind not in JOINT_TYPES:
        raise r.fail("urdf", f"{what}: type {excerpt(kind)} is not a URDF joint type {JOINT_TYPES}")
    origin, rpy = pose(r, e.find("origin"), what)
    axis = np.array([1.0, 0.0, 0.0])
    if kind not in ("fixed", "floating") and e.find("axis") is not None:
        axis = np.array(numbers(r, e.find("axis"), "xyz", 3, "1 0 0", what))
    limit = None
    element = e.find("limit")
    if element is not None:
        lower, upper, effort, velocity = (
            numbers(r, element, key, 1, default, what)[0]
            for key, default in (
                ("lower", "0"),
                ("upper", "0"),
                ("effort", None),
                ("velocity", None),
            )
        )
        limit = Limit(lower, upper, effort, velocity)
    elif kind in ("revolute", "prismatic"):
        raise r.fail("urdf", f"{what}: a {kind} joint needs a <limit> (the URDF format's rule)")
    damping = friction = 0.0
    element = e.find("dynamics")
    if element is not None:
        damping = numbers(r, element, "damping", 1, "0", what)[0]
        friction = numbers(r, element, "friction", 1, "0", what)[0]
    mimic = e.find("mimic")
    return UrdfJoint(
        name=name,
        type=kind,
        parent=ends[0],
        child=ends[1],
        origin=origin,
        rpy=rpy,
        axis=axis,
        limit=limit,
        damping=damping,
        friction=friction,
        mimic=None if mimic is None else mimic.get("joint"),
    )


def pose(r: Reader, origin: ET.Element | None, what: str) -> tuple[np.ndarray, tuple]:
    """An ``<origin xyz rpy>`` (both default to zeros) as a 4x4 pose, and its rpy."""
    if origin is None:
        return np.eye(4), (0.0, 0.0, 0.0)
    xyz = numbers(r, origin, "xyz", 3, "0 0 0", what)
    rpy = numbers(r, origin, "rpy", 3, "0 0 0", what)
    t = np.eye(4)
    t[:3, :3] = rpy_rotation(*rpy)
    t[:3, 3] = xyz
    return t, tuple(rpy)


def rpy_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) as Pinocchio's parser makes it: urdfdom's normalised
    quaternion of the angles, then Eigen's matrix of a quaternion (so that the numbers agree
    with Pinocchio's to the last bits, not only to rounding)."""
    sr, cr = math.sin(roll / 2), math.cos(roll / 2)
    sp, cp = math.sin(pitch / 2), math.cos(pitch / 2)
    sy, cy = math.sin(yaw / 2), math.cos(yaw / 2)
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    w = cr * cp * cy + sr * sp * sy
    s = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / s, y / s, z / s, w / s
    tx, ty, tz = 2 * x, 2 * y, 2 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return np.array(
        [
            [1 - (tyy + tzz), txy - twz, txz + twy],
            [txy + twz, 1 - (txx + tzz), tyz - twx],
            [txz - twy, tyz + twx, 1 - (txx + tyy)],
        ]
    )


def link_inertia(r: Reader, link: ET.Element, file: str) -> Inertia:
    """A link's ``<inertial>`` in the link frame (zero without one: massless, as the format
    says); every number it needs must be there and finite, and the mass >= 0."""
    inertial = link.find("inertial")
    if inertial is None:
        return ZERO
    what = f"link {link.get('name')!r} <inertial> in {file}"
    mass = inertial.find("mass")
    if mass is None:
        raise r.fail("urdf", f"{what}: <mass> is missing")
    (m,) = numbers(r, mass, "value", 1, None, what)
    if not m >= 0:
        raise r.fail("urdf", f"{what}: mass must be >= 0, got {m}")
    tensor = inertial.find("inertia")
    if tensor is None:
        raise r.fail("urdf", f"{what}: <inertia> is missing")
    ixx, ixy, ixz, iyy, iyz, izz = (
        numbers(r, tensor, key, 1, None, what)[0]
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    )
    frame, _ = pose(r, inertial.find("origin"), what)
    rot = frame[:3, :3]
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return Inertia(m, frame[:3, 3], rot @ tensor @ rot.T)


def numbers(
    r: Reader, element: ET.Element, attribute: str, count: int, default: str | None, what: str
) -> list[float]:
    """The ``count`` finite numbers of an XML attribute (``default`` when it is absent)."""
    text = element.get(attribute, default)
    label = "mass" if element.tag == "mass" else f"<{element.tag} {attribute}>"
    if text is None:
        raise r.fail("urdf", f"{what}: {label} is missing")
    parts = text.split()
    try:
        if len(parts) != count or any("_" in p for p in parts):
            raise ValueError
        values = [float(p) for p in parts]
    except ValueError:
        plural = f"{count} numbers" if count > 1 else "a number"
        raise r.fail("urdf", f"{what}: {label} {excerpt(text)} is not {plural}") from None
    if not all(math.isfinite(v) for v in values):
        raise r.fail("urdf", f"{what}: {label} {excerpt(text)} is not finite")
    return values
