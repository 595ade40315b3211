"""URDF arms, read through Pinocchio's URDF parser.

The parser resolves fixed joints, inertia placement and limits as the URDF specification says;
a hand-written reader would have to re-implement all of that. What the parser lets through
silently, or does not survive, is checked on the URDF's XML here: before parsing, that the
joints form a tree (a link with two parent joints crashes the parser); after, a ``<mimic>``
(ignored by the parser), an ``<inertial>`` it cannot read (it prints to stderr and makes the
link massless), a zero axis and implausible numbers. What the parser prints to stderr is
captured: its first error becomes the one-line message. This is the one
module of the description layer that imports Pinocchio: ``arm.load_arm`` imports it only for URDF
arm files, so DH and MDH arms and system files load without it.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import spatial
from .chain import Inertial, Joint
from .fields import Reader, beyond, check_inertia, excerpt


def _resolve_urdf(r: Reader, spec: str, base_dir: Path) -> Path:
    if spec.startswith("example-robot-data:"):
        rel = spec.split(":", 1)[1]
        root = example_robot_data_root()
        p = root / rel
    else:
        p = (base_dir / spec) if not Path(spec).is_absolute() else Path(spec)
    if not p.is_file():
        raise r.fail("urdf", f"URDF file {str(p)!r} not found")
    return p


def example_robot_data_root() -> Path:
    for entry in sys.path:
        cand = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if cand.is_dir():
            return cand
    raise FileNotFoundError("example-robot-data is not installed (pip install example-robot-data)")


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
    robot = _read_tree(r, path)
    full = _build_model(r, path)
    # Links only: a URDF may name a joint like a link, and a joint frame is not the link's frame.
    if not full.existFrame(tip, pin.FrameType.BODY):
        raise r.fail("tip_link", f"no link {tip!r} in {path.name}")
    tip_frame = full.frames[full.getFrameId(tip, pin.FrameType.BODY)]
    chain = []
    jid = tip_frame.parentJoint
    while jid != 0:
        chain.append(jid)
        jid = full.parents[jid]
    chain.reverse()
    if not chain:
        raise r.fail("tip_link", f"{tip!r} is fixed to the URDF root: no joint moves it")
    base = data.get("base_link")
    root_base = np.eye(4)  # the arm base (base_link) in the URDF root frame
    if base is not None:
        r.string(base, "base_link")
        if (
            not full.existFrame(base, pin.FrameType.BODY)
            or full.frames[full.getFrameId(base, pin.FrameType.BODY)].parentJoint != 0
        ):
            raise r.fail("base_link", f"{base!r} is not a link fixed to the URDF root")
        root_base = full.frames[full.getFrameId(base, pin.FrameType.BODY)].placement.homogeneous
    # Lock every joint off the base-to-tip chain at zero; Pinocchio merges their inertias.
    locked = [j for j in range(1, full.njoints) if j not in chain]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    _check_urdf_xml(r, robot, path.name, {full.names[j] for j in chain}, tip)
    # Motion subspaces S (in each joint's own frame) give the axis whatever joint type the parser
    # chose: its aligned RX..PZ, or the generic wrapper of an unaligned (tilted, negative) axis.
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    joints = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = model.names[j]
        if model.parents[j] != j - 1:
            raise r.fail("urdf", f"joint {name!r} does not continue a serial chain")
        ov = overrides.pop(name, {})
        # reshaped: with nv = 1 the binding returns the 6 x 1 Jacobian as a vector
        jacobian = np.asarray(pin.getJointJacobian(model, data, j, pin.LOCAL))
        subspace = jacobian.reshape(6, model.nv)[:, jm.idx_v]
        kind, axis = _urdf_axis(r, jm, subspace, f"joint {name!r} in {path.name}", ov)
        inertia = model.inertias[j]
        _check_urdf_inertia(
            r,
            inertia,
            f"the link moved by joint {name!r} in {path.name}",
            triangle=not ov.get("non_physical_inertia", False),
        )
        placement = model.jointPlacements[j].homogeneous
        if j == 1:
            # Joint placements are in the URDF root frame; the arm's base is base_link.
            placement = spatial.inverse_transform(root_base) @ placement
        lo = float(model.lowerPositionLimit[jm.idx_q])
        hi = float(model.upperPositionLimit[jm.idx_q])
        if "limits" in ov:
            lo, hi = ov["limits"]
            for k, v in enumerate((lo, hi)):  # written in deg (revolute) or m (prismatic)
                problem = beyond("angle" if kind == "revolute" else "length", v)
                if problem:
                    raise r.fail(f"{ov['limits_field']}[{k}]", problem)
            if kind == "revolute":
                lo, hi = math.radians(lo), math.radians(hi)
        elif not lo < hi:
            # URDF defaults a missing lower/upper to 0: a joint that could not move.
            raise r.fail(
                "urdf",
                f"joint {name!r} in {path.name} has limits [{lo}, {hi}] "
                "(lower must be below upper); give limits in its [[joints]] "
                "entry",
            )
        if "effort" in ov:
            effort = ov["effort"]
        else:
            # <limit effort> is required by the URDF format (Pinocchio's parser refuses a
            # negative one); 0, or a value that is not finite, cannot be a torque limit.
            effort = float(model.effortLimit[jm.idx_v])
            if not (math.isfinite(effort) and effort > 0):
                raise r.fail(
                    "urdf",
                    f"joint {name!r} in {path.name} has <limit effort> "
                    f"{effort} (must be positive and finite); give effort in "
                    "its [[joints]] entry",
                )
        what = f"joint {name!r} in {path.name}"
        if "limits" not in ov:  # rad or m, from the URDF
            for label, v in (("lower limit", lo), ("upper limit", hi)):
                _plausible(r, what, "joint_limit" if kind == "revolute" else "length", v, label)
        _plausible(r, what, "effort", effort, "effort")
        _plausible(r, what, "length", float(np.abs(placement[:3, 3]).max()), "origin coordinate")
        velocity = _urdf_velocity(r, model, jm.idx_v, kind, what, ov)
        drive = _urdf_drive(r, model, jm.idx_v, f"joint {name!r} in {path.name}")
        drive.update(ov.get("drive", {}))
        joints.append(
            Joint(
                name=name,
                kind=kind,
                placement=spatial._snap(placement),
                axis=axis,
                link=Inertial(
                    mass=float(inertia.mass),
                    com=np.array(inertia.lever),
                    inertia=np.array(inertia.inertia),
                ),
                lower=lo,
                upper=hi,
                effort=effort,
                velocity=velocity,
                **drive,
            )
        )
    if overrides:
        raise r.fail("joints", f"no joint named {sorted(overrides)} on the chain to {tip!r}")
    tip_in_model = model.frames[model.getFrameId(tip, pin.FrameType.BODY)]
    hand = spatial._snap(tip_in_model.placement.homogeneous) @ tool
    _plausible(
        r, f"link {tip!r} in {path.name}", "length", float(np.abs(hand[:3, 3]).max()), "offset"
    )
    return joints, hand


def _read_tree(r: Reader, path: Path) -> ET.Element:
    """The URDF's ``<robot>`` element, once its links and joints are checked to form the tree
    the format requires: unique names, both ends of every joint existing links, one parent
    joint per link and one root. Pinocchio's parser crashes on a link with two parents."""
    try:
        robot = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise r.fail("urdf", f"cannot read {path.name}: {exc}") from None
    if robot.tag != "robot":
        tag = robot.tag if len(robot.tag) <= 40 else robot.tag[:37] + "..."
        raise r.fail("urdf", f"cannot read {path.name}: its root element <{tag}> is not <robot>")
    links = _unique_names(r, robot, "link", path.name)
    _unique_names(r, robot, "joint", path.name)
    parent_joint: dict = {}  # child link -> joint name
    parent_link: dict = {}  # child link -> parent link
    for joint in robot.findall("joint"):
        name = joint.get("name")
        ends = []
        for end in ("parent", "child"):
            element = joint.find(end)
            link = element.get("link") if element is not None else None
            if link not in links:
                raise r.fail(
                    "urdf",
                    f"joint {name!r} in {path.name}: {end} {link!r} is not a link of the file",
                )
            ends.append(link)
        parent, child = ends
        if child in parent_joint:
            raise r.fail(
                "urdf",
                f"link {child!r} in {path.name} is the child of joints {parent_joint[child]!r} "
                f"and {name!r}: a kinematic loop; a URDF describes a tree (the system file "
                "closes the loops, through the grasps)",
            )
        parent_joint[child], parent_link[child] = name, parent
    for link in links:  # every way up must end at a root, not run in a circle
        seen = {link}
        while link in parent_link:
            link = parent_link[link]
            if link in seen:
                raise r.fail(
                    "urdf",
                    f"joint {parent_joint[link]!r} in {path.name} closes a kinematic loop; a "
                    "URDF describes a tree (the system file closes the loops, through the grasps)",
                )
            seen.add(link)
    roots = sorted(links - set(parent_joint))
    if len(roots) != 1:
        raise r.fail(
            "urdf",
            f"{path.name} has {len(roots)} root links {excerpt(roots)} (links without a parent "
            "joint); a URDF has exactly one",
        )
    return robot


def _unique_names(r: Reader, robot: ET.Element, tag: str, file: str) -> set:
    """The names of the ``<tag>`` elements, each given once."""
    names: set = set()
    for element in robot.findall(tag):
        name = element.get("name")
        if name in names or name is None:
            raise r.fail("urdf", f"{file}: {tag} {name!r} is defined twice or unnamed")
        names.add(name)
    return names


@contextlib.contextmanager
def _stderr_into(file):
    """Point file descriptor 2 (where the parser's C++ writes) at ``file`` for the block."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        os.dup2(file.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _build_model(r: Reader, path: Path):
    """Pinocchio's model of the whole URDF; the parser's first error (it prints them to stderr
    and raises a generic one) is the message of a file it cannot read."""
    with tempfile.TemporaryFile() as log:
        with _stderr_into(log):
            try:
                return pin.buildModelFromUrdf(str(path))
            except (ValueError, RuntimeError) as exc:
                failure = str(exc)
        log.seek(0)
        printed = log.read().decode("utf-8", "replace").splitlines()
    errors = [line.split(":", 1)[1].strip() for line in printed if line.startswith("Error:")]
    detail = errors[0] if errors else failure
    if len(detail) > 200:  # the parser's messages are one line; a long one is cut
        detail = detail[:197] + "..."
    raise r.fail("urdf", f"cannot read {path.name}: {detail}")


def _urdf_velocity(r: Reader, model, v: int, kind: str, what: str, ov: dict) -> float:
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
    velocity = float(model.velocityLimit[v])
    if not velocity > 0:
        raise r.fail(
            "urdf",
            f"{what} has <limit velocity> {velocity} (must be positive); give velocity in its "
            "[[joints]] entry",
        )
    if math.isfinite(velocity):  # inf: a continuous joint without <limit>, no limit given
        _plausible(r, what, bound, math.degrees(velocity) if revolute else velocity, "velocity")
    return velocity


def _urdf_drive(r: Reader, model, v: int, what: str) -> dict:
    """Armature, and <dynamics damping friction> as viscous and symmetric Coulomb friction
    (joint side), from Pinocchio's parse of the URDF; negative values are refused."""
    damping, friction = float(model.damping[v]), float(model.friction[v])
    for key, value in (("damping", damping), ("friction", friction)):
        if not value >= 0:
            raise r.fail("urdf", f"{what}: <dynamics {key}> must be >= 0, got {value}")
        _plausible(r, what, "friction", value, f"<dynamics {key}>")
    return dict(
        armature=float(model.armature[v]), viscous=damping, coulomb=(friction, 0.0 - friction)
    )  # 0.0 - 0.0 is +0.0, not -0.0


def _plausible(r: Reader, what: str, kind: str, value: float, label: str) -> None:
    """The bound a TOML field of this kind gets (fields.PLAUSIBLE), for a value from the URDF."""
    problem = beyond(kind, value)
    if problem:
        raise r.fail("urdf", f"{what}: {label} {problem}")


def _check_urdf_inertia(r: Reader, inertia, what: str, triangle: bool) -> None:
    """The checks a DH row's inertial gets, for a (merged) URDF link; Pinocchio's parser makes
    none, so a negative mass or a non-physical tensor would otherwise pass silently."""
    mass = float(inertia.mass)
    if not mass >= 0:
        raise r.fail("urdf", f"{what}: mass must be >= 0, got {mass}")
    _plausible(r, what, "mass", mass, "mass")
    _plausible(r, what, "length", float(np.abs(inertia.lever).max()), "centre of mass coordinate")
    _plausible(r, what, "inertia", float(np.abs(inertia.inertia).max()), "inertia entry")
    check_inertia(
        np.array(inertia.inertia),
        lambda problem: r.fail("urdf", f"{what}: {problem}"),
        triangle=triangle,
    )


_CONTINUOUS = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)


def _urdf_axis(r: Reader, jm, subspace: np.ndarray, what: str, ov: dict) -> tuple[str, np.ndarray]:
    """Kind and unit axis of a one-DoF joint from its motion subspace ``subspace`` (6: linear,
    angular, in the joint frame). Pinocchio makes +x, +y, +z axes its aligned joint types
    (JointModelRX .. PZ) and any other axis, negative ones included, the unaligned types behind
    its generic JointModel wrapper (which has no ``axis``); S is the same for both. A continuous
    joint (JointModelRUB*, nq = 2) is revolute once its [[joints]] entry gives limits."""
    short = jm.shortname()
    continuous = short in _CONTINUOUS
    if jm.nv == 1 and (jm.nq == 1 or continuous):
        lin, ang = subspace[:3], subspace[3:]
        for kind, move, still in (("revolute", ang, lin), ("prismatic", lin, ang)):
            norm = float(np.linalg.norm(move))
            if norm > 0 and float(np.abs(still).max()) <= 1e-12 * norm:
                if continuous and "limits" not in ov:
                    break
                return kind, spatial._snap(move / norm)
    if continuous:
        raise r.fail(
            "urdf",
            f"{what} is continuous; only revolute (with limits) and prismatic joints are "
            "supported: give it limits in its [[joints]] entry",
        )
    raise r.fail(
        "urdf",
        f"{what} is {short}; only revolute (with limits) and prismatic joints are supported "
        "(a continuous joint needs limits in its [[joints]] entry)",
    )


def _check_urdf_xml(r: Reader, robot: ET.Element, file: str, chain: set[str], tip: str) -> None:
    """What Pinocchio's parser passes silently, read from the URDF itself: a ``<mimic>`` on a
    joint of the chain (or on one whose motion would follow a chain joint), an unreadable
    ``<inertial>`` on a link the chain moves (the parser prints to stderr and drops it, making
    the link massless), a zero axis on the chain (it becomes a joint that cannot move) and an
    origin rpy beyond the plausible angle on the way to the tip. A link with no ``<inertial>``
    is massless by the URDF format, and allowed. ``robot`` has passed ``_read_tree``."""
    parent_joint = {}  # child link -> (joint name, parent link)
    for joint in robot.findall("joint"):
        parent_joint[joint.find("child").get("link")] = (joint.get("name"), joint)

    def moved(link: str | None) -> bool:
        while link in parent_joint:
            name, joint = parent_joint[link]
            if name in chain:
                return True
            link = joint.find("parent").get("link")
        return False

    on_path = set()  # the joints from the root to the tip
    link = tip
    while link in parent_joint:
        name, joint = parent_joint[link]
        on_path.add(name)
        link = joint.find("parent").get("link")
    for joint in robot.findall("joint"):
        name = joint.get("name")
        what = f"joint {name!r} in {file}"
        if name in chain:
            axis = joint.find("axis")
            if axis is not None:
                xyz = _numbers(r, axis, "xyz", 3, "1 0 0", what)
                # URDF writes unit axes; below 1e-6 no direction is left to normalise
                if math.sqrt(sum(v * v for v in xyz)) < 1e-6:
                    raise r.fail("urdf", f"{what}: <axis xyz> {axis.get('xyz')!r} is zero")
        origin = joint.find("origin")
        if origin is not None and (name in on_path or moved(joint.find("child").get("link"))):
            for v in _numbers(r, origin, "rpy", 3, "0 0 0", what):
                _plausible(r, what, "angle", math.degrees(v), "<origin rpy>")
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        leader = mimic.get("joint")
        if name in chain:
            raise r.fail(
                "urdf",
                f"joint {name!r} in {file} has <mimic joint={leader!r}>: mimic joints are "
                "not supported (it would move as an independent joint); remove the <mimic> to "
                "make it one, or end the arm (tip_link) before it",
            )
        if leader in chain and moved(joint.find("child").get("link")):
            raise r.fail(
                "urdf",
                f"joint {name!r} in {file} mimics chain joint {leader!r}: mimic joints are "
                "not supported (off the chain it would be locked at zero); remove its <mimic> "
                "to accept that, or make it a fixed joint",
            )
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if inertial is not None and moved(link.get("name")):
            _check_inertial_xml(r, inertial, f"link {link.get('name')!r} <inertial> in {file}")


def _numbers(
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


def _check_inertial_xml(r: Reader, inertial, what: str) -> None:
    def numbers(element, attribute: str, count: int, default: str | None) -> list[float]:
        return _numbers(r, element, attribute, count, default, what)

    mass = inertial.find("mass")
    if mass is None:
        raise r.fail("urdf", f"{what}: <mass> is missing")
    (m,) = numbers(mass, "value", 1, None)
    if not m >= 0:
        raise r.fail("urdf", f"{what}: mass must be >= 0, got {m}")
    tensor = inertial.find("inertia")
    if tensor is None:
        raise r.fail("urdf", f"{what}: <inertia> is missing")
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        numbers(tensor, key, 1, None)
    origin = inertial.find("origin")
    if origin is not None:
        numbers(origin, "xyz", 3, "0 0 0")
        numbers(origin, "rpy", 3, "0 0 0")
