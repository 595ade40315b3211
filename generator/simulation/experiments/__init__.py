"""The paper's experiments (§5) run in a simulated cell, and what is measured of them.

- ``scenarios``: the configs ``track``, ``press`` and ``surface``, bound to a system with their
  references (z_d, u_d, du_d, h_d as the C runtime takes them) and start states;
- ``cell``: a cell assembled once (system, profile, plant, periods, generated folder, gains);
  ``harness``: the closed loop of a controller and a cell's plant (``run_cell``, ``run``,
  ``write_csv``); ``closed_loop``: the runtime in that loop with the operator's preparation
  (``cell_for``, ``simulate_cell``, ``simulate``);
- ``metrics``: RMS errors, internal wrench, contact-force errors, and the targets; ``plots``: the
  Fig. 4-like PNGs (matplotlib);
- ``attribution``: the track's internal wrench attributed to the cell's effects, one at a time;
  ``robustness``: the robustness grid and Monte-Carlo;
- ``cli``: ``multiarm simulate`` and ``multiarm robustness``.
"""
