"""The controller side of a simulated cell: the C runtime and how its gains are designed.

- ``gains``: the gain tables designed on the dual PUMA (``GAINS``, ``IDEAL_GAINS``) and the
  ``Gains`` record; ``gain_rule``: the same for any system by a stated rule; ``force_loop``: the
  loops' discrete models and margins;
- ``runtime_controller``: the C runtime (law (7)) as the controller of a simulated plant;
  ``model_folder``: the generated C it is compiled with, checked against the system (or
  generated into the build cache);
- ``identification``: the payload identified at rest, as a cell's operator would, on a plant
  the caller gives.

The controller's design never imports a plant's implementation (an import-linter contract): it
knows the plant only through its profile (``plant.profile``) and environment.
"""
