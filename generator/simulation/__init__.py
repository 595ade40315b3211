"""Closed-loop simulation of the paper's experiments (§5), in three parts that compose one way.

- ``plant``: what the controller acts on — Pinocchio's closed chain and MuJoCo, the plant
  profiles (realistic, ideal), wrist sensors, environments (scale, sinusoidal surface);
- ``control``: the C runtime as the controller, its generated folder, its gains (tables, the
  gain rule, the loop analysis) and payload identification — never a plant's implementation;
- ``experiments``: the scenarios, the cell assembled once and the loop that runs them
  (``cell``, ``harness``, ``closed_loop``), metrics, plots, attribution, robustness and the CLI.

``experiments`` imports both others; ``control`` imports only ``plant``'s profile and
environment; ``plant`` imports neither (import-linter contracts in pyproject.toml). This package
re-exports what a user of the simulation reaches for.
"""

from .control.gains import GAINS, Gains
from .control.runtime_controller import RuntimeController
from .experiments import metrics
from .experiments.cell import Cell
from .experiments.closed_loop import cell_for, simulate, simulate_cell
from .experiments.harness import run, run_cell, write_csv
from .experiments.scenarios import (
    EXPERIMENTS,
    Motion,
    PathCheck,
    Press,
    References,
    Scenario,
    Surface,
    Track,
    experiment_by_name,
)
from .plant import PLANT_FACTORIES
from .plant.environment import ContactState, Roughness, Scale, SinusoidalSurface
from .plant.interface import Measurement, PlantInterface
from .plant.pinocchio_plant import Plant
from .plant.profile import (
    Encoders,
    GraspCompliance,
    ModelMismatch,
    PlantProfile,
    perturbed_system,
    profile_by_name,
)
from .plant.sensors import ForceSensors, SensorNoise

__all__ = [
    "EXPERIMENTS",
    "Cell",
    "cell_for",
    "run_cell",
    "simulate_cell",
    "GAINS",
    "ContactState",
    "Gains",
    "RuntimeController",
    "metrics",
    "simulate",
    "Measurement",
    "Motion",
    "PathCheck",
    "Plant",
    "Press",
    "References",
    "Roughness",
    "Scale",
    "Scenario",
    "SensorNoise",
    "SinusoidalSurface",
    "Surface",
    "Track",
    "experiment_by_name",
    "run",
    "write_csv",
    "PLANT_FACTORIES",
    "ForceSensors",
    "PlantInterface",
    "Encoders",
    "GraspCompliance",
    "ModelMismatch",
    "PlantProfile",
    "perturbed_system",
    "profile_by_name",
]
