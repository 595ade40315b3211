"""The numeric oracle beside the pipeline: Pinocchio models built from the same descriptions
(``models``), Pinocchio's closed chain of r arms and a free-flying object (``closed_chain``), and
the comparisons of the symbolic model with them (``agreement`` per arm, ``check`` per system).
All of it is Pinocchio: without the [check] extra, importing any of it says so in one line."""

from ..extras import require

require("check", "generator.reference (Pinocchio, the independent reference)")

from .models import HAND, ArmReference, add_arm, arm_model, friction_torque  # noqa: E402

__all__ = ["HAND", "ArmReference", "add_arm", "arm_model", "friction_torque"]
