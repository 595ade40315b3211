"""multiarm: symbolic models and C code for several arms rigidly holding one object."""
from .arm import ArmDescription, Inertial, Joint, load_arm, preset_names
from .fields import DescriptionError

__version__ = "0.1.0"
__all__ = ["ArmDescription", "Inertial", "Joint", "DescriptionError", "load_arm", "preset_names",
           "__version__"]
