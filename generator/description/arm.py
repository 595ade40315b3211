"""Arm description: a serial chain of joints with link inertias, rotor inertia, friction and a
hand frame.

Every arm, whatever its source (standard DH, modified DH or URDF), is converted into one canonical
form used by all later stages: each joint has a fixed placement relative to the previous joint's
frame (at zero joint value) followed by a revolute or prismatic motion about a unit axis of its own
frame; the link it drives carries its inertial parameters in that joint frame. This is Pinocchio's
joint-frame convention, so the reference model is built from it without re-interpretation.

Units: SI throughout; **all angles in arm and system files are in degrees** (DH alpha and
offset, joint limits of revolute joints, tool rpy, named configurations); in Python everything is
in radians.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np

from . import spatial
from .chain import ArmDescription, Inertial, Joint, links_massless
from .fields import Reader, beyond, excerpt, not_found, parse_toml, read_toml

ANGLE_UNIT = "deg"
JOINT_KINDS = ("revolute", "prismatic")
CONVENTIONS = ("dh", "mdh", "urdf")


# --------------------------------------------------------------------------------------------
# Loading


def preset_names() -> list[str]:
    """Names of the arm files shipped in the package."""
    return sorted(
        p.name[:-5]
        for p in resources.files("generator.presets.arms").iterdir()
        if p.name.endswith(".toml")
    )


def load_arm(name_or_path: str | Path) -> ArmDescription:
    """Load an arm from a preset name (see ``preset_names()``) or a TOML file path."""
    name = str(name_or_path)
    if name in preset_names():
        text = (resources.files("generator.presets.arms") / f"{name}.toml").read_text("utf-8")
        path = f"<preset {name}>"
        data = parse_toml(text, path)
    else:
        p = Path(name)
        if not p.is_file():
            raise not_found(name, "arm", preset_names())
        path, data = str(p), read_toml(p)
    return parse_arm(data, Reader(path), Path(path).parent)


_TOP_KEYS = (
    "name",
    "convention",
    "source",
    "urdf",
    "base_link",
    "tip_link",
    "tool",
    "joints",
    "configurations",
)


def parse_arm(data: dict, reader: Reader, base_dir: Path = Path(".")) -> ArmDescription:
    """Validate a parsed TOML table and convert it to the canonical description."""
    r = reader
    r.table(data, "", required=("name", "convention"), optional=_TOP_KEYS)
    name = r.string(data["name"], "name")
    if not (name.isascii() and name.isidentifier()):
        raise r.fail(
            "name", f"{excerpt(name)} must be a C identifier (letters, digits, underscore)"
        )
    convention = r.string(data["convention"], "convention", CONVENTIONS)
    source = r.string(data.get("source", ""), "source")
    tool = _read_pose(r, data.get("tool", {}), "tool")
    if convention == "urdf":
        # Imported here, not at the top: only URDF arms read a URDF file.
        from .urdf import _resolve_urdf, urdf_joints

        overrides = _urdf_overrides(r, data.get("joints", []))
        joints, tool = urdf_joints(r, data, base_dir, tool, overrides)
        # Kept for the generated manifest, which hashes every input file.
        urdf_spec = r.string(data["urdf"], "urdf")
        urdf_path = str(_resolve_urdf(r, urdf_spec, base_dir))
    else:
        urdf_spec = urdf_path = ""
        for key in ("urdf", "base_link", "tip_link"):
            if key in data:
                raise r.fail(key, 'only allowed with convention = "urdf"')
        joints, tool = _dh_joints(r, data.get("joints"), convention, tool)
    names = [j.name for j in joints]
    for k, nm in enumerate(names):
        if names.index(nm) != k:
            raise r.fail(f"joints[{k}].name", f"duplicate joint name {excerpt(nm)}")
    bare = [k for k, j in enumerate(joints) if j.armature == 0.0]
    if bare and links_massless(joints):
        # D is then zero on that joint: every model built on the arm is singular (a single
        # massless link, e.g. a URDF flange without <inertial>, is left to the check)
        raise r.fail(
            f"joints[{bare[0]}]",
            f"every link is massless and inertia-free and joint {excerpt(joints[bare[0]].name)} "
            "has no armature: the joint-space inertia D is singular; give the links their "
            "masses or every joint an armature",
        )
    configs = {}
    cfg = data.get("configurations", {})
    r.table(cfg, "configurations", optional=cfg.keys() if isinstance(cfg, dict) else ())
    for key, value in cfg.items():
        f = f"configurations.{key}"
        # deg (revolute) or m (prismatic), each under its own bound
        q = [
            r.number(v, f"{f}[{k}]", bound=_limit_bound(j.kind))
            for k, (v, j) in enumerate(zip(r.numbers(value, f, len(joints)), joints, strict=True))
        ]
        configs[key] = np.array(
            [math.radians(v) if j.kind == "revolute" else v for v, j in zip(q, joints, strict=True)]
        )
        for k, (x, j) in enumerate(zip(configs[key], joints, strict=True)):
            # a named configuration is where the arm is put (home, a start pose): inside the
            # joint's range, as the plant and the path check require of every pose
            if not j.lower - 1e-12 <= x <= j.upper + 1e-12:
                unit, scale = ("deg", math.degrees) if j.kind == "revolute" else ("m", float)
                raise r.fail(
                    f"{f}[{k}]",
                    f"{q[k]:g} {unit} lies outside the limits [{scale(j.lower):g}, "
                    f"{scale(j.upper):g}] {unit} of joint {excerpt(j.name)}",
                )
    return ArmDescription(
        name=name,
        joints=tuple(joints),
        tool=tool,
        source=source,
        path=r.file,
        urdf=urdf_spec,
        urdf_path=urdf_path,
        configurations=configs,
    )


def _read_pose(r: Reader, value, fld: str) -> np.ndarray:
    """A pose table {xyz = [m], rpy = [deg]} (URDF roll-pitch-yaw)."""
    r.table(value, fld, optional=("xyz", "rpy"))
    xyz = r.vector(value.get("xyz", [0, 0, 0]), f"{fld}.xyz", 3, bound="length")
    rpy = np.radians(r.vector(value.get("rpy", [0, 0, 0]), f"{fld}.rpy", 3, bound="angle"))
    return spatial.transform(spatial.rpy_matrix(*rpy), xyz)


_DRIVE_KEYS = ("armature", "viscous", "coulomb", "motor")
_DH_KEYS = (
    "name",
    "type",
    "a",
    "d",
    "alpha",
    "offset",
    "theta",
    "limits",
    "effort",
    "velocity",
    "mass",
    "com",
    "inertia",
    "non_physical_inertia",
) + _DRIVE_KEYS


def _dh_joints(r: Reader, rows, convention: str, tool: np.ndarray):
    if not isinstance(rows, list) or not rows:
        raise r.fail("joints", "expected a non-empty array of tables [[joints]]")
    constants = []  # per joint: the DH link frame in the joint frame
    joints = []
    prev_link = np.eye(4)  # standard DH: constant part of the previous row, Tz Tx Rx
    for k, row in enumerate(rows):
        f = f"joints[{k}]"
        r.table(row, f, required=("a", "d", "alpha"), optional=_DH_KEYS)
        kind = r.string(row.get("type", "revolute"), f"{f}.type", JOINT_KINDS)
        a = r.number(row["a"], f"{f}.a", bound="length")
        d = r.number(row["d"], f"{f}.d", bound="length")
        alpha = math.radians(r.number(row["alpha"], f"{f}.alpha", bound="angle"))
        if kind == "revolute":
            if "theta" in row:
                raise r.fail(
                    f"{f}.theta", "a revolute joint's angle is the joint variable; use offset"
                )
            theta = math.radians(r.number(row.get("offset", 0.0), f"{f}.offset", bound="angle"))
            d_const = d
        else:
            theta = math.radians(r.number(row.get("theta", 0.0), f"{f}.theta", bound="angle"))
            d_const = d + r.number(row.get("offset", 0.0), f"{f}.offset", bound="length")
        inertial_raw = _read_inertial(r, row, f)
        if convention == "dh":
            # frame_j = frame_(j-1) Rz(theta + q) Tz(d) Tx(a) Rx(alpha); joint frame before Tz(d).
            placement = prev_link @ spatial.hom(spatial.rot_z(theta))
            link_const = (
                spatial.trans(0, 0, d_const)
                @ spatial.trans(a, 0, 0)
                @ spatial.hom(spatial.rot_x(alpha))
            )
            prev_link = link_const
        else:
            # Craig: frame_j = frame_(j-1) Rx(alpha_(j-1)) Tx(a_(j-1)) Rz(theta_j) Tz(d_j); row j
            # holds alpha_(j-1), a_(j-1). Rz(q) and Tz(d) commute, so the joint frame is frame_j
            # (revolute), or frame_j before the joint's own travel (prismatic).
            placement = (
                spatial.hom(spatial.rot_x(alpha))
                @ spatial.trans(a, 0, 0)
                @ spatial.hom(spatial.rot_z(theta))
                @ spatial.trans(0, 0, d_const)
            )
            link_const = np.eye(4)
        inertial = _move_inertial(inertial_raw, link_const)
        lower, upper = _read_limits(r, row, f, kind)
        effort = _read_effort(r, row, f)
        velocity = _read_velocity(r, row, f, kind)
        drive = _read_drive(r, row, f)
        name = r.string(row.get("name", f"joint{k + 1}"), f"{f}.name")
        joints.append(
            Joint(
                name=name,
                kind=kind,
                placement=placement,
                axis=np.array([0.0, 0.0, 1.0]),
                link=inertial,
                lower=lower,
                upper=upper,
                effort=effort,
                velocity=velocity,
                **drive,
            )
        )
        constants.append(link_const)
    # The hand frame sits on the last DH frame (standard DH) or the last joint frame (MDH).
    return joints, spatial._snap(constants[-1] @ tool) if convention == "dh" else tool


def _read_inertial(r: Reader, row: dict, f: str) -> Inertial:
    mass = r.number(row.get("mass", 0.0), f"{f}.mass", minimum=0.0, bound="mass")
    com = r.vector(row.get("com", [0, 0, 0]), f"{f}.com", 3, bound="length")
    waive = r.boolean(row.get("non_physical_inertia", False), f"{f}.non_physical_inertia")
    inertia = r.inertia(row.get("inertia", [0, 0, 0]), f"{f}.inertia", triangle=not waive)
    return Inertial(mass=mass, com=com, inertia=inertia)


def _move_inertial(inertial: Inertial, pose: np.ndarray) -> Inertial:
    """Express link parameters given in a frame at ``pose`` (in the joint frame) in the joint
    frame."""
    rot = pose[:3, :3]
    return Inertial(
        mass=inertial.mass,
        com=pose[:3, :3] @ inertial.com + pose[:3, 3],
        inertia=rot @ inertial.inertia @ rot.T,
    )


def _read_limits(r: Reader, row: dict, f: str, kind: str) -> tuple[float, float]:
    if "limits" not in row:
        return -math.inf, math.inf
    # written in degrees (revolute) or metres (prismatic)
    lo, hi = r.vector(row["limits"], f"{f}.limits", 2, bound=_limit_bound(kind))
    if lo >= hi:
        raise r.fail(f"{f}.limits", f"lower limit {lo} must be below upper limit {hi}")
    if kind == "revolute":
        lo, hi = math.radians(lo), math.radians(hi)
    return lo, hi


def _limit_bound(kind: str) -> str:
    return "angle" if kind == "revolute" else "length"


def _read_effort(r: Reader, row: dict, f: str) -> float:
    """The joint torque (force) limit, N m (N): positive and finite; inf when not given."""
    if "effort" not in row:
        return math.inf
    return r.number(row["effort"], f"{f}.effort", positive=True, bound="effort")


def _read_velocity(r: Reader, row: dict, f: str, kind: str | None) -> float:
    """The joint speed limit: positive and finite, deg/s for a revolute joint (rad/s returned)
    and m/s for a prismatic one; inf when not given. ``kind`` None returns the number as
    written (a URDF override, converted once the joint's kind is known)."""
    if "velocity" not in row:
        return math.inf
    bound = {"revolute": "angular_speed", "prismatic": "linear_speed"}.get(kind)
    v = r.number(row["velocity"], f"{f}.velocity", positive=True, bound=bound)
    return math.radians(v) if kind == "revolute" else v


def _read_drive(r: Reader, row: dict, f: str) -> dict:
    """Rotor inertia and friction, joint side, or from a motor table {inertia, gear_ratio,
    viscous, coulomb} (motor side, converted: G^2 J_m, G^2 B, |G| Tc)."""
    if "motor" in row:
        for key in ("armature", "viscous", "coulomb"):
            if key in row:
                raise r.fail(
                    f"{f}.{key}", "give either a motor table or joint-side values, not both"
                )
        m = r.table(
            row["motor"],
            f"{f}.motor",
            required=("gear_ratio",),
            optional=("inertia", "viscous", "coulomb"),
        )
        g = r.number(m["gear_ratio"], f"{f}.motor.gear_ratio", nonzero=True, bound="gear_ratio")
        jm = r.number(
            m.get("inertia", 0.0), f"{f}.motor.inertia", minimum=0.0, bound="motor_inertia"
        )
        b = r.number(m.get("viscous", 0.0), f"{f}.motor.viscous", minimum=0.0, bound="friction")
        tc = _read_coulomb(r, m.get("coulomb", [0.0, 0.0]), f"{f}.motor.coulomb")
        # the joint-side values the motor side amounts to get the joint-side bounds
        armature, viscous = g * g * jm, g * g * b
        coulomb = (abs(g) * tc[0], abs(g) * tc[1])
        for what, kind, value in (
            ("reflected rotor inertia G^2 J_m", "armature", armature),
            ("reflected viscous friction G^2 B", "friction", viscous),
            ("reflected Coulomb friction |G| Tc", "friction", max(coulomb[0], -coulomb[1])),
        ):
            problem = beyond(kind, value)
            if problem:
                raise r.fail(f"{f}.motor", f"{what}: {problem}")
        return dict(armature=armature, viscous=viscous, coulomb=coulomb)
    return dict(
        armature=r.number(row.get("armature", 0.0), f"{f}.armature", minimum=0.0, bound="armature"),
        viscous=r.number(row.get("viscous", 0.0), f"{f}.viscous", minimum=0.0, bound="friction"),
        coulomb=_read_coulomb(r, row.get("coulomb", [0.0, 0.0]), f"{f}.coulomb"),
    )


def _read_coulomb(r: Reader, value, f: str) -> tuple[float, float]:
    pos, neg = r.vector(value, f, 2, bound="friction")
    if pos < 0:
        raise r.fail(f"{f}[0]", f"Tc+ (positive velocity) must be >= 0, got {pos}")
    if neg > 0:
        raise r.fail(f"{f}[1]", f"Tc- (negative velocity) must be <= 0, got {neg}")
    return float(pos), float(neg)


_URDF_JOINT_KEYS = ("name", "limits", "effort", "velocity", "non_physical_inertia") + _DRIVE_KEYS


def _urdf_overrides(r: Reader, rows) -> dict:
    if not isinstance(rows, list):
        raise r.fail("joints", "expected an array of tables [[joints]] naming URDF joints")
    out = {}
    for k, row in enumerate(rows):
        f = f"joints[{k}]"
        r.table(row, f, required=("name",), optional=_URDF_JOINT_KEYS)
        name = r.string(row["name"], f"{f}.name")
        if name in out:
            raise r.fail(f"{f}.name", f"duplicate joint name {excerpt(name)}")
        drive = _read_drive(r, row, f)
        # Only what the entry gives replaces the URDF's values (a motor table gives all three).
        entry = {
            "drive": drive if "motor" in row else {k: v for k, v in drive.items() if k in row},
            "non_physical_inertia": r.boolean(
                row.get("non_physical_inertia", False), f"{f}.non_physical_inertia"
            ),
        }
        if "limits" in row:
            # deg or m: the URDF says which (urdf.py checks the bound of that kind)
            lo, hi = r.vector(row["limits"], f"{f}.limits", 2)
            if lo >= hi:
                raise r.fail(f"{f}.limits", f"lower limit {lo} must be below upper limit {hi}")
            entry["limits"] = (lo, hi)
            entry["limits_field"] = f"{f}.limits"
        if "effort" in row:
            entry["effort"] = _read_effort(r, row, f)
        if "velocity" in row:
            entry["velocity"] = _read_velocity(r, row, f, None)
            entry["velocity_field"] = f"{f}.velocity"
        out[name] = entry
    return out
