"""The plant side of a simulated cell: what the controller acts on and what its sensors read.

- ``interface``: what the loop needs of a plant (``PlantInterface``), of an environment, and the
  true wrenches of one state (``Measurement``);
- ``pinocchio_plant``: Pinocchio's closed chain, with its parts ``rigid_grasp`` (6D constraints),
  ``grasp_springs`` (the compliant grasp) and ``integrators`` (RK4, Euler, ROS2);
- ``mujoco_plant`` and ``mjcf``: an independent engine (welds, soft for a compliant profile),
  sharing no dynamics code with the first, and the MJCF it is built from;
- ``profile``: the realistic and ideal plant profiles (grasp compliance, torque limits, delay,
  wrist sensors, encoders, seeded model mismatch);
- ``sensors``: the wrist force/torque sensors' errors; ``environment``: the scale and the
  sinusoidal surface.

The plants a simulation can run on, by name (``multiarm simulate --plant``): each entry of
``PLANT_FACTORIES`` is a factory ``factory(system, environment=, profile=, **options)``
returning a ``interface.PlantInterface``; ``system`` is the PLANT's description
(``profile.perturbed_system`` already applied), ``profile`` a ``profile.PlantProfile``. Both are
imported on first use: a MuJoCo run need not load the Pinocchio plant's parts, nor a Pinocchio
run a second engine.
"""

from __future__ import annotations


def pinocchio_plant(system, environment=None, profile=None, **options):
    """The Pinocchio plant (``pinocchio_plant.pinocchio_plant``)."""
    from .pinocchio_plant import pinocchio_plant as factory

    return factory(system, environment=environment, profile=profile, **options)


def mujoco_plant(system, environment=None, profile=None, **options):
    """The MuJoCo plant (``mujoco_plant.mujoco_plant``)."""
    from .mujoco_plant import mujoco_plant as factory

    return factory(system, environment=environment, profile=profile, **options)


PLANT_FACTORIES: dict = {"pinocchio": pinocchio_plant, "mujoco": mujoco_plant}
"""Plant name -> factory."""
