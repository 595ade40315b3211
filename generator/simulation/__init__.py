"""Closed-loop simulation of the paper's experiments (§5), in three parts that compose one way.

- ``plant``: what the controller acts on — Pinocchio's closed chain and MuJoCo, the plant
  profiles (realistic, ideal), wrist sensors, environments (scale, sinusoidal surface);
- ``control``: the C runtime as the controller, its generated folder, its gains (tables, the
  gain rule, the loop analysis) and payload identification — never a plant's implementation;
- ``experiments``: the scenarios, the cell assembled once and the loop that runs them
  (``cell``, ``harness``, ``closed_loop``), metrics, plots, attribution, robustness and the CLI.

``experiments`` imports both others; ``control`` imports only ``plant``'s profile and
environment; ``plant`` imports neither (import-linter contracts in pyproject.toml). This package
re-exports what a user of the simulation reaches for, each imported on first use: the command
line's parsers live in ``experiments`` and must not load Pinocchio and MuJoCo at every start,
and a name used without the [sim] extra says so in one line (``generator.extras``).
"""

from __future__ import annotations

import importlib

from ..extras import require

_EXPORTS = {
    "GAINS": ".control.gains",
    "Gains": ".control.gains",
    "RuntimeController": ".control.runtime_controller",
    "metrics": ".experiments.metrics",
    "Cell": ".experiments.cell",
    "cell_for": ".experiments.closed_loop",
    "simulate": ".experiments.closed_loop",
    "simulate_cell": ".experiments.closed_loop",
    "run": ".experiments.harness",
    "run_cell": ".experiments.harness",
    "write_csv": ".experiments.harness",
    "EXPERIMENTS": ".experiments.scenarios",
    "Motion": ".experiments.scenarios",
    "PathCheck": ".experiments.scenarios",
    "Press": ".experiments.scenarios",
    "References": ".experiments.scenarios",
    "Scenario": ".experiments.scenarios",
    "Surface": ".experiments.scenarios",
    "Track": ".experiments.scenarios",
    "experiment_by_name": ".experiments.scenarios",
    "PLANT_FACTORIES": ".plant",
    "ContactState": ".plant.environment",
    "Roughness": ".plant.environment",
    "Scale": ".plant.environment",
    "SinusoidalSurface": ".plant.environment",
    "Measurement": ".plant.interface",
    "PlantInterface": ".plant.interface",
    "Plant": ".plant.pinocchio_plant",
    "Encoders": ".plant.profile",
    "GraspCompliance": ".plant.profile",
    "ModelMismatch": ".plant.profile",
    "PlantProfile": ".plant.profile",
    "perturbed_system": ".plant.profile",
    "profile_by_name": ".plant.profile",
    "ForceSensors": ".plant.sensors",
    "SensorNoise": ".plant.sensors",
}
"""Name -> the module that defines it (``metrics`` is the module itself)."""

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    require("sim", f"generator.simulation.{name}")
    module = importlib.import_module(_EXPORTS[name], __name__)
    value = module if name == "metrics" else getattr(module, name)
    globals()[name] = value  # once: later uses are plain attribute reads
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
