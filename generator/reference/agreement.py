"""Agreement of the symbolic per-arm model with Pinocchio at random and named states.

Used by ``multiarm demo`` and the tests: both report the same maximum relative errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..description.arm import ArmDescription
from ..model.accuracy import WorstError, relative_error
from ..model.symbolic_arm import ArmModelOptions, SymbolicArm
from .models import ArmReference

QUANTITIES = ("T", "J", "Jdot_qdot", "D", "E")


def random_states(
    arm: ArmDescription, count: int, rng: np.random.Generator, speed: float = 2.0
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Joint positions uniform within the limits (±π where unlimited), velocities uniform in
    ±speed; velocities are never exactly zero, where Coulomb friction is discontinuous."""
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    states = []
    for _ in range(count):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-speed, speed, arm.n)
        qd[qd == 0.0] = 1e-3
        states.append((q, qd))
    return states


def named_states(arm: ArmDescription, rng: np.random.Generator, speed: float = 2.0):
    """The arm's named configurations, each with a random non-zero velocity."""
    return [
        (name, q, rng.uniform(0.1, speed, arm.n) * rng.choice([-1, 1], arm.n))
        for name, q in arm.configurations.items()
    ]


def evaluate(model: SymbolicArm, ref: ArmReference, q, qd) -> dict[str, float]:
    """Relative error of every quantity at one state."""
    friction = model.options.friction
    width = model.options.smooth_width
    ours = [np.array(x) for x in model.bundle(q, qd)]
    theirs = [
        ref.fk(q),
        ref.jacobian(q),
        ref.Jdot_qdot(q, qd),
        ref.mass_matrix(q),
        ref.bias(q, qd, friction, width),
    ]
    return {
        k: relative_error(a.reshape(b.shape), b)
        for k, a, b in zip(QUANTITIES, ours, theirs, strict=True)
    }


@dataclass
class Agreement:
    label: str
    states: int
    max_error: dict
    """Quantity -> the worst relative error (NaN when the model gave NaN at some state)."""
    where: dict = field(default_factory=dict)
    """Quantity -> the state (q, qd) of its worst error."""

    def row(self) -> str:
        return f"{self.label:<34} {self.states:>6} " + " ".join(
            f"{self.max_error[k]:>9.1e}" for k in QUANTITIES
        )

    def non_finite(self) -> list[str]:
        """One line per quantity whose worst error is not a number, naming the state."""
        lines = []
        for k in QUANTITIES:
            if not math.isfinite(self.max_error[k]):
                q, qd = self.where[k]
                lines.append(
                    f"  {k}: {self.max_error[k]} at q = {np.round(q, 6).tolist()}, "
                    f"qd = {np.round(qd, 6).tolist()}"
                )
        return lines


def agreement(
    arm: ArmDescription, options: ArmModelOptions, samples: int, seed: int, label: str
) -> Agreement:
    """Maximum relative error of each quantity over random and named states."""
    model = SymbolicArm(arm, options)
    ref = ArmReference(arm, options.gravity, options.rotors)
    rng = np.random.default_rng(seed)
    states = random_states(arm, samples, rng) + [(q, qd) for _, q, qd in named_states(arm, rng)]
    worst = {k: WorstError() for k in QUANTITIES}
    for q, qd in states:
        for k, e in evaluate(model, ref, q, qd).items():
            worst[k].add(e, (q, qd))
    return Agreement(
        label,
        len(states),
        {k: w.value for k, w in worst.items()},
        {k: w.where for k, w in worst.items()},
    )


def header() -> str:
    return f"{'arm / options':<34} {'states':>6} " + " ".join(f"{k:>9}" for k in QUANTITIES)
