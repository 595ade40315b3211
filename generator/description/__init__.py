"""Stage 1 of the pipeline: arm and system descriptions, read from TOML (DH, MDH, URDF) and
validated up front. Nothing here derives a model; ``kinematics`` has just enough forward
kinematics to check that a system's grasps close, ``inverse_kinematics`` and ``closure`` solve
the homes (or bases) that close a partial system (``multiarm close``) and ``system_file`` writes
it back. URDF files are read in pure Python (``urdf_xml``, ``urdf``): the layer imports no
Pinocchio."""

from .arm import ArmDescription, Inertial, Joint, load_arm, preset_names
from .fields import DescriptionError
from .system import (
    ArmMount,
    Contact,
    ObjectDescription,
    PartialSystem,
    SystemDescription,
    load_partial_system,
    load_system,
    system_presets,
)

__all__ = [
    "ArmDescription",
    "ArmMount",
    "Contact",
    "DescriptionError",
    "Inertial",
    "Joint",
    "ObjectDescription",
    "PartialSystem",
    "SystemDescription",
    "load_arm",
    "load_partial_system",
    "load_system",
    "preset_names",
    "system_presets",
]
