"""System description: r arms on fixed bases rigidly grasping one object (paper §2).

A system file names the arms (preset, arm file or URDF arm file), where each base stands in the
world frame Σ0, how each hand holds the object (the object frame Σa expressed in the hand frame,
which fixes the virtual stick l_hi), a home configuration at which every grasp closes, the
object's inertia, an optional environment contact and the selection matrices of the hybrid law.
Angles are in degrees, like arm files.

``load_system`` reads a complete system (every home given, the grasps closing there).
``load_partial_system`` validates everything else and leaves the homes optional and the grasps
open: the input of ``multiarm close`` (``closure``), which solves the homes or the bases.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from . import spatial
from .arm import ArmDescription, _read_pose, load_arm
from .arm import preset_names as arm_presets
from .fields import Reader, did_you_mean, excerpt, not_found, parse_toml, read_text
from .kinematics import hand_jacobian, hand_pose
from .names import prefix_problem

DEFAULT_S_E = (1, 1, 0, 1, 1, 1)
"""The paper's experiments: force control along z of the contact frame, position elsewhere."""
CLOSURE_TOLERANCE = 1e-6
"""Largest position (m) or rotation (rad) mismatch between the object poses the arms imply at
their home configurations; published dimensions have 4-5 digits, so 1e-6 catches a wrong grasp
without rejecting rounding of a written-out pose."""
MIN_JOINTS = 6
"""A rigidly grasping hand must follow every object twist, so each arm needs >= 6 joints
(otherwise J is not of full row rank 6r and J⁺ is no right inverse: equation (6) is wrong)."""
SINGULAR_TOLERANCE = 1e-6
"""Smallest singular value of a hand Jacobian at home, relative to its largest, below which the
home configuration counts as singular (J⁻¹ / J⁺ of the model blow up there)."""


@dataclass(frozen=True)
class ArmMount:
    """One arm of the system."""

    arm: ArmDescription
    """The arm's description."""
    base: np.ndarray
    """(4, 4) pose of the arm's base frame in the world frame Σ0."""
    grasp: np.ndarray
    """(4, 4) pose of the object frame Σa in the hand frame; its translation is l_hi in hand
    coordinates (from the hand origin O_hi to the object's centre of mass O_a)."""
    home: np.ndarray
    """Joint configuration (rad) at which this grasp closes with all others."""


PAYLOAD_LAYOUT = ("m", "c_x", "c_y", "c_z", "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz")
"""The object's inertial parameters as one vector, the run-time input ``payload`` of the
generated code (docs/model.md#object-dynamics): mass (kg), centre of mass c from O_a in Σa (m),
inertia about the centre of mass in Σa axes (kg m²; I_xy, I_xz, I_yz are the off-diagonal
entries of the inertia matrix, not products of inertia with the opposite sign)."""
PAYLOAD_SIZE = len(PAYLOAD_LAYOUT)


@dataclass(frozen=True)
class ObjectDescription:
    """The grasped rigid object."""

    mass: float
    """Mass, kg, > 0."""
    inertia: np.ndarray
    """(3, 3) inertia about the centre of mass, axes of Σa, positive definite."""
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) centre of mass c in Σa, from the object frame's origin O_a (m); 0 by default."""

    def payload(self) -> np.ndarray:
        """The parameter vector ``payload`` (PAYLOAD_LAYOUT) of this object."""
        i = np.asarray(self.inertia, dtype=float)
        return np.array(
            [
                float(self.mass),
                *np.asarray(self.com, dtype=float).reshape(3),
                i[0, 0],
                i[1, 1],
                i[2, 2],
                i[0, 1],
                i[0, 2],
                i[1, 2],
            ]
        )

    @classmethod
    def from_payload(cls, payload) -> ObjectDescription:
        """The object of a ``payload`` vector (PAYLOAD_LAYOUT); not validated."""
        p = np.asarray(payload, dtype=float).reshape(PAYLOAD_SIZE)
        return cls(mass=float(p[0]), inertia=inertia_from_entries(p[4:10]), com=p[1:4].copy())


def inertia_from_entries(v) -> np.ndarray:
    """(3, 3) inertia matrix from [I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]."""
    v = np.asarray(v, dtype=float).reshape(6)
    return np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])


@dataclass(frozen=True)
class Contact:
    """Where the object touches the environment."""

    point: np.ndarray
    """O_e in Σa (m)."""
    rotation: np.ndarray
    """(3, 3) orientation of the contact frame Σe in Σa."""


TARGET_NAMES: dict[str, tuple[str, ...]] = {
    "track": (
        "position_rms_mm",
        "orientation_rms_deg",
        "internal_force_rms_N",
        "internal_moment_rms_Nm",
    ),
    "press": ("contact_hold_mean_abs_N", "contact_hold_rms_N"),
    "surface": ("contact_error_max_N", "contact_error_stop_max_N"),
}
"""The realistic-profile targets a system file may set in ``[targets.<experiment>]``, or for one
named hardware in ``[targets.<hardware>.<experiment>]`` (the metric names of
``simulation.experiments.metrics``; limits in the metric's unit, > 0)."""


HARDWARE_NAMES = ("paper", "modern")
"""The named hardware a system file's ``[hardware] name`` may give (``simulation.plant.hardware``:
the paper's cell, today's torque-controlled arms)."""


@dataclass(frozen=True)
class SystemDescription:
    """A validated multi-arm system."""

    name: str
    """System name, the default prefix of its generated C."""
    gravity: np.ndarray
    """Gravity vector in Σ0, m/s^2."""
    arms: tuple[ArmMount, ...]
    """The r arms, in the order of the paper's index i."""
    object: ObjectDescription
    """The held object."""
    contact: Contact
    """The environment contact (at O_a, aligned with Σa, when the file gives none)."""
    s_e: np.ndarray
    """Selection S_e (6 flags; 1 = position controlled) for the contact wrench/object motion."""
    s_i: np.ndarray
    """Selection S_i (6(r−1) flags) for the internal wrench/motion."""
    path: str = "<memory>"
    """The file it was read from."""
    object_pose: np.ndarray | None = None
    """(4, 4) pose of Σa in Σ0 at the home configuration, when the file gives it
    (``[object] pose``); the grasps must then close at it, not merely agree."""
    hardware: tuple[tuple[str, object], ...] = ()
    """The file's ``[hardware]`` (name, period, encoder_resolution, joint_torque_sensing; each
    optional): what its cell runs on when a command names none (default the paper's)."""
    targets: tuple[tuple[str, str, str, float], ...] = ()
    """(hardware, experiment, metric, limit) the file sets in ``[targets.<experiment>]``
    (hardware "": any) and ``[targets.<hardware>.<experiment>]`` (``TARGET_NAMES``,
    ``HARDWARE_NAMES``), in place of the default limits; none by default."""

    def target_limits(self, experiment: str, hardware: str | None = None) -> dict[str, float]:
        """The limits this system sets for ``experiment`` (metric name -> limit) on the named
        ``hardware`` (its own limits over the file's general ones; a hardware changed from its
        named one, "paper+custom", or None takes the general ones only)."""
        general = {k: v for h, e, k, v in self.targets if e == experiment and h == ""}
        own = {k: v for h, e, k, v in self.targets if e == experiment and h == hardware}
        return {**general, **own}

    @property
    def r(self) -> int:
        return len(self.arms)

    @property
    def n(self) -> int:
        return sum(m.arm.n for m in self.arms)

    @property
    def joint_counts(self) -> tuple[int, ...]:
        return tuple(m.arm.n for m in self.arms)

    @property
    def slices(self) -> tuple[slice, ...]:
        """Each arm's slice of θ (and θ̇, τ, σ): arm 0's joints first."""
        ends = np.cumsum(self.joint_counts)
        return tuple(
            slice(int(e - n), int(e)) for e, n in zip(ends, self.joint_counts, strict=True)
        )

    def split(self, x) -> list:
        """A joint-space vector of all arms cut into one piece per arm."""
        return [x[s] for s in self.slices]

    def base_gravity(self, i: int) -> np.ndarray:
        """Gravity in the base frame of arm i (what its per-arm model is built with)."""
        return self.arms[i].base[:3, :3].T @ self.gravity

    @property
    def home(self) -> np.ndarray:
        return np.concatenate([m.home for m in self.arms])


@dataclass(frozen=True)
class PartialSystem:
    """A system file validated in everything but its homes and their closure
    (``load_partial_system``)."""

    system: SystemDescription
    """The system; an arm without a home has ``seed_configuration(arm)`` there, and nothing
    says that the grasps close or that the homes are regular."""
    given_home: tuple[bool, ...]
    """Per arm: whether the file gives its home."""
    data: dict
    """The file's tables as read (``tomllib``), for writing the system back."""
    base_dir: Path | None
    """The folder arm files are relative to (None for a preset)."""
    text: str = ""
    """The file's text, when read from one (its comments are not in ``data``)."""


def seed_configuration(arm: ArmDescription) -> np.ndarray:
    """The middle of each joint's limits (0 where a limit is infinite): where an arm without a
    home stands in a ``PartialSystem``."""
    lo, hi = arm.lower, arm.upper
    return np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)


# --------------------------------------------------------------------------------------------


def system_presets() -> list[str]:
    return sorted(
        p.name[:-5]
        for p in resources.files("generator.presets.systems").iterdir()
        if p.name.endswith(".toml")
    )


def load_system(name_or_path: str | Path) -> SystemDescription:
    """Load a system from a preset name (see ``system_presets()``) or a TOML file path."""
    text, r, base_dir = _read_system_file(name_or_path)
    return parse_system(parse_toml(text, r.file), r, base_dir)


def load_partial_system(name_or_path: str | Path) -> PartialSystem:
    """Load a system whose homes may be missing and whose grasps need not close (the input of
    ``multiarm close``); every other field is validated as by ``load_system``."""
    text, r, base_dir = _read_system_file(name_or_path)
    return parse_partial_system(parse_toml(text, r.file), r, base_dir, text)


def _read_system_file(name_or_path: str | Path) -> tuple[str, Reader, Path | None]:
    name = str(name_or_path)
    if name in system_presets():
        text = (resources.files("generator.presets.systems") / f"{name}.toml").read_text("utf-8")
        path, base_dir = f"<preset {name}>", None
    else:
        p = Path(name)
        if not p.is_file():
            raise not_found(name, "system", system_presets())
        text, path, base_dir = read_text(p), str(p), p.parent
    return text, Reader(path), base_dir


def parse_system(data: dict, r: Reader, base_dir: Path | None = None) -> SystemDescription:
    """A complete system from a file's tables: ``parse_partial_system``, then every home
    required, closing the grasps (``CLOSURE_TOLERANCE``) and regular."""
    partial = parse_partial_system(data, r, base_dir)
    for k, given in enumerate(partial.given_home):
        if not given:
            raise r.fail(
                f"arms[{k}].home",
                f"missing required key: this is a partial system; {_CLOSE_HINT}",
            )
    _check_closure(r, partial.system)
    _check_home_regular(r, partial.system)
    return partial.system


def parse_partial_system(
    data: dict, r: Reader, base_dir: Path | None = None, text: str = ""
) -> PartialSystem:
    """Every field of a system file validated except what depends on the homes: each home is
    optional and the grasps need not close there."""
    r.table(
        data,
        "",
        required=("name", "arms", "object"),
        optional=("gravity", "contact", "selection", "description", "targets", "hardware"),
    )
    name = r.string(data["name"], "name")
    problem = prefix_problem(name)  # the name is the default prefix of the generated C
    if problem:
        raise r.fail("name", f"{excerpt(name)} {problem}")
    if "description" in data:
        r.string(data["description"], "description")
    gravity = r.vector(data.get("gravity", [0.0, 0.0, -9.81]), "gravity", 3, bound="gravity")
    rows = data["arms"]
    if not isinstance(rows, list) or not rows:
        raise r.fail("arms", "expected a non-empty array of tables [[arms]] (r >= 1)")
    mounts, given = [], []
    for k, row in enumerate(rows):
        f = f"arms[{k}]"
        r.table(row, f, required=("arm", "base", "grasp"), optional=("home",))
        arm = _load_member_arm(r, r.string(row["arm"], f"{f}.arm"), f"{f}.arm", base_dir)
        if arm.n < MIN_JOINTS:
            raise r.fail(
                f"{f}.arm",
                f"arm {arm.name!r} has {arm.n} joints; a rigid grasp needs "
                f"at least {MIN_JOINTS} (the hand must follow every "
                "object twist)",
            )
        base = _read_pose(r, row["base"], f"{f}.base")
        grasp = _read_pose(r, row["grasp"], f"{f}.grasp")
        home = _read_home(r, row["home"], f"{f}.home", arm) if "home" in row else None
        mounts.append(
            ArmMount(
                arm=arm,
                base=base,
                grasp=grasp,
                home=seed_configuration(arm) if home is None else home,
            )
        )
        given.append(home is not None)
    obj = r.table(data["object"], "object", required=("mass", "inertia"), optional=("com", "pose"))
    mass = r.number(obj["mass"], "object.mass", positive=True, bound="mass")
    inertia = r.inertia(obj["inertia"], "object.inertia", definite=True)
    com = r.vector(obj.get("com", [0.0, 0.0, 0.0]), "object.com", 3, bound="length")
    pose = _read_pose(r, obj["pose"], "object.pose") if "pose" in obj else None
    contact = Contact(point=np.zeros(3), rotation=np.eye(3))
    if "contact" in data:
        c = r.table(data["contact"], "contact", required=("point",), optional=("rpy",))
        # Read each key under its own name, so that errors name contact.point / contact.rpy.
        point = r.vector(c["point"], "contact.point", 3, bound="length")
        rpy = np.radians(r.vector(c.get("rpy", [0, 0, 0]), "contact.rpy", 3, bound="angle"))
        contact = Contact(point=point, rotation=spatial.rpy_matrix(*rpy))
    nr = len(mounts)
    sel = r.table(data.get("selection", {}), "selection", optional=("S_e", "S_i"))
    s_e = r.flags(sel.get("S_e", list(DEFAULT_S_E)), "selection.S_e", 6)
    s_i = r.flags(sel.get("S_i", [0] * 6 * (nr - 1)), "selection.S_i", 6 * (nr - 1))
    system = SystemDescription(
        name=name,
        gravity=gravity,
        arms=tuple(mounts),
        object=ObjectDescription(mass=mass, inertia=inertia, com=com),
        contact=contact,
        s_e=s_e,
        s_i=s_i,
        path=r.file,
        object_pose=pose,
        targets=_read_targets(r, data.get("targets", {})),
        hardware=_read_hardware(r, data.get("hardware", {})),
    )
    return PartialSystem(
        system=system, given_home=tuple(given), data=data, base_dir=base_dir, text=text
    )


def _read_hardware(r: Reader, value) -> tuple[tuple[str, object], ...]:
    """``[hardware]``: name (one of ``HARDWARE_NAMES``), period (s, (0, 0.1]),
    encoder_resolution (rad, (0, 0.1]) and joint_torque_sensing (a boolean), each optional."""
    row = r.table(
        value,
        "hardware",
        optional=("name", "period", "encoder_resolution", "joint_torque_sensing"),
    )
    out: list[tuple[str, object]] = []
    if "name" in row:
        name = r.string(row["name"], "hardware.name")
        if name not in HARDWARE_NAMES:
            raise r.fail("hardware.name", f"{excerpt(name)} is not one of {list(HARDWARE_NAMES)}")
        out.append(("name", name))
    for key in ("period", "encoder_resolution"):
        if key in row:
            out.append((key, r.number(row[key], f"hardware.{key}", positive=True, maximum=0.1)))
    if "joint_torque_sensing" in row:
        key = "joint_torque_sensing"
        out.append((key, r.boolean(row[key], f"hardware.{key}")))
    return tuple(out)


def _read_targets(r: Reader, value) -> tuple[tuple[str, str, str, float], ...]:
    """``[targets.<experiment>]`` and ``[targets.<hardware>.<experiment>]`` tables: known
    hardware, experiments and metrics, positive limits."""
    out = []

    def experiments(table, where: str, hardware: str) -> None:
        for exp, row in r.table(table, where, optional=tuple(TARGET_NAMES)).items():
            for key, limit in r.table(row, f"{where}.{exp}", optional=TARGET_NAMES[exp]).items():
                out.append(
                    (hardware, exp, key, r.number(limit, f"{where}.{exp}.{key}", positive=True))
                )

    value = r.table(value, "targets", optional=tuple(TARGET_NAMES) + HARDWARE_NAMES)
    experiments({k: v for k, v in value.items() if k in TARGET_NAMES}, "targets", "")
    for hw in HARDWARE_NAMES:
        if hw in value:
            experiments(value[hw], f"targets.{hw}", hw)
    return tuple(out)


def _read_home(r: Reader, value, field: str, arm: ArmDescription) -> np.ndarray:
    """A home in the file's units (degrees for revolute joints, m for prismatic), inside the
    joint limits, in rad / m."""
    home_deg = np.array(
        [
            r.number(v, f"{field}[{j}]", bound="angle" if jt.kind == "revolute" else "length")
            for j, (v, jt) in enumerate(
                zip(r.numbers(value, field, arm.n), arm.joints, strict=True)
            )
        ]
    )
    home = np.array(
        [
            np.radians(v) if j.kind == "revolute" else v
            for v, j in zip(home_deg, arm.joints, strict=True)
        ]
    )
    for j, (v, joint) in enumerate(zip(home, arm.joints, strict=True)):
        if not joint.lower <= v <= joint.upper:
            raise r.fail(f"{field}[{j}]", f"outside the joint limits of {joint.name!r}")
    return home


def _load_member_arm(r: Reader, spec: str, field: str, base_dir: Path | None) -> ArmDescription:
    if spec in arm_presets():
        return load_arm(spec)
    path = Path(spec) if base_dir is None or Path(spec).is_absolute() else base_dir / spec
    if not path.is_file():
        raise r.fail(
            field,
            f"{excerpt(spec)} is neither an arm preset {arm_presets()} nor an arm file"
            + did_you_mean(spec, arm_presets()),
        )
    return load_arm(path)


BASE_CLEARANCE = 0.2
"""m: bases closer than this overlap — an arm's base is 0.15 m or more across (a UR5's is
149 mm), so two arms this close stand in one another (a copy-paste of a base, most often);
``close`` and ``check`` warn, the model itself does not mind."""


def coincident_bases(system: SystemDescription) -> list[tuple[int, int, float]]:
    """(i, j, distance m) of every pair of arms whose base origins are closer than
    ``BASE_CLEARANCE``."""
    out = []
    for i in range(system.r):
        for j in range(i + 1, system.r):
            d = float(np.linalg.norm(system.arms[i].base[:3, 3] - system.arms[j].base[:3, 3]))
            if d < BASE_CLEARANCE:
                out.append((i, j, d))
    return out


def base_warnings(system: SystemDescription) -> list[str]:
    """One line per pair of overlapping bases (``coincident_bases``)."""
    return [
        f"warning: arms[{i}] and arms[{j}] have bases {d * 1e3:.3g} mm apart (closer than "
        f"{BASE_CLEARANCE * 1e3:g} mm): the two arms' bases overlap; is one base a copy?"
        for i, j, d in coincident_bases(system)
    ]


def object_pose_through(mount: ArmMount, q: np.ndarray) -> np.ndarray:
    """The object pose in Σ0 that arm ``mount`` implies at joint configuration q."""
    return mount.base @ hand_pose(mount.arm, q) @ mount.grasp


def closure_residuals(system: SystemDescription) -> list[tuple[float, float]]:
    """Per arm, the distance (m) and the rotation angle (rad) between the object pose it implies
    at its home and the reference pose: ``system.object_pose`` when given, else arm 0's."""
    poses = [object_pose_through(m, m.home) for m in system.arms]
    ref = poses[0] if system.object_pose is None else system.object_pose
    return [pose_mismatch(pose, ref) for pose in poses]


def pose_mismatch(pose: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """(distance of the origins (m), rotation angle between the frames (rad)) of two poses."""
    dp = float(np.linalg.norm(pose[:3, 3] - reference[:3, 3]))
    rel = reference[:3, :3].T @ pose[:3, :3]
    return dp, float(np.linalg.norm(spatial.rotation_vector(rel)))


_CLOSE_HINT = (
    "`multiarm close FILE` solves the homes (or --place-bases the bases) and writes a closed file"
)


def _check_closure(r: Reader, system: SystemDescription) -> None:
    where = "arm 0" if system.object_pose is None else "object.pose"
    for k, (dp, angle) in enumerate(closure_residuals(system)):
        if dp > CLOSURE_TOLERANCE or angle > CLOSURE_TOLERANCE:
            raise r.fail(
                f"arms[{k}].grasp",
                f"the grasps do not close at the home "
                f"configurations: arm {k} puts the object {dp:.3g} m and "
                f"{np.degrees(angle):.3g} deg away from where {where} puts it; "
                f"{_CLOSE_HINT}",
            )


def _check_home_regular(r: Reader, system: SystemDescription) -> None:
    for k, m in enumerate(system.arms):
        sv = np.linalg.svd(hand_jacobian(m.arm, m.home), compute_uv=False)
        if sv[-1] <= SINGULAR_TOLERANCE * sv[0]:
            raise r.fail(
                f"arms[{k}].home",
                f"singular configuration: the hand Jacobian's "
                f"singular values are {np.round(sv, 9).tolist()} (smallest relative "
                f"to largest must exceed {SINGULAR_TOLERANCE:g})",
            )
