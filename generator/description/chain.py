"""The canonical form of an arm: a serial chain of joints, each with a fixed placement relative to
the previous joint's frame (at zero joint value) followed by a revolute or prismatic motion about
a unit axis of its own frame; the link it drives carries its inertial parameters in that joint
frame. This is Pinocchio's joint-frame convention, so the reference model is built from it
without re-interpretation. ``arm`` reads DH and MDH tables into it, ``urdf`` URDF files.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Inertial:
    """Inertial parameters of one link, in the frame of the joint that drives it."""

    mass: float
    """Mass in kg, >= 0."""
    com: np.ndarray
    """Centre of mass (3,), m, in the joint frame."""
    inertia: np.ndarray
    """Inertia tensor (3, 3) about the centre of mass, kg m^2, joint-frame axes."""


@dataclass(frozen=True)
class Joint:
    """One joint and the link it drives."""

    name: str
    """Joint name, unique within the arm."""
    kind: str
    """"revolute" or "prismatic"."""
    placement: np.ndarray
    """(4, 4) pose of this joint's frame in the previous joint's frame (the arm base for the first)
    at zero joint value."""
    axis: np.ndarray
    """Unit joint axis (3,) in this joint's frame."""
    link: Inertial
    """The link moved by this joint."""
    lower: float = -math.inf
    """Lower position limit (rad or m)."""
    upper: float = math.inf
    """Upper position limit (rad or m)."""
    armature: float = 0.0
    """Rotor inertia reflected to the joint, G^2 J_m (Pinocchio's armature), kg m^2."""
    viscous: float = 0.0
    """Joint-side viscous friction coefficient, N m s/rad (N s/m)."""
    coulomb: tuple[float, float] = (0.0, 0.0)
    """Joint-side Coulomb friction (Tc+ >= 0 for positive velocity, Tc- <= 0 for negative)."""
    effort: float = math.inf
    """Joint torque (force) limit |tau| <= effort, N m (N); inf when the description gives none."""
    velocity: float = math.inf
    """Joint speed limit |qd| <= velocity, rad/s (m/s); inf when the description gives none."""


@dataclass(frozen=True)
class ArmDescription:
    """A validated serial arm, in the canonical joint-frame form."""

    name: str
    """Arm name (a C identifier fragment)."""
    joints: tuple[Joint, ...]
    """The chain, from the base outwards."""
    tool: np.ndarray
    """(4, 4) pose of the hand frame in the last joint's frame."""
    source: str = ""
    """Where the parameters come from."""
    path: str = "<memory>"
    """The file it was read from."""
    urdf: str = ""
    """For a URDF arm, the arm file's ``urdf`` key as written (e.g.
    ``example-robot-data:panda_description/urdf/panda.urdf`` or a path relative to the arm
    file); empty for DH and MDH arms."""
    urdf_path: str = ""
    """For a URDF arm, the URDF file it was built from (resolved); empty otherwise."""
    configurations: dict = field(default_factory=dict)
    """Named configurations (rad), e.g. qz, qr."""

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints])

    @property
    def effort(self) -> np.ndarray:
        """Joint torque (force) limits, N m (N); inf where the description gives none."""
        return np.array([j.effort for j in self.joints])

    @property
    def velocity(self) -> np.ndarray:
        """Joint speed limits, rad/s (m/s); inf where the description gives none."""
        return np.array([j.velocity for j in self.joints])

    def without_rotors(self) -> ArmDescription:
        """The same arm with zero rotor inertia."""
        return _replace_joints(self, armature=0.0)

    def without_friction(self) -> ArmDescription:
        """The same arm with zero viscous and Coulomb friction."""
        return _replace_joints(self, viscous=0.0, coulomb=(0.0, 0.0))

    @property
    def has_friction(self) -> bool:
        return any(j.viscous != 0 or j.coulomb != (0.0, 0.0) for j in self.joints)

    @property
    def has_coulomb_friction(self) -> bool:
        return any(j.coulomb != (0.0, 0.0) for j in self.joints)


def links_massless(joints) -> bool:
    """Whether every link of ``joints`` has zero mass and zero inertia: the arm's joint-space
    inertia is then its rotors' alone (zero without them)."""
    return not any(j.link.mass > 0.0 or np.any(j.link.inertia) for j in joints)


def _replace_joints(arm: ArmDescription, **changes) -> ArmDescription:
    joints = tuple(dataclasses.replace(j, **changes) for j in arm.joints)
    return dataclasses.replace(arm, joints=joints)
