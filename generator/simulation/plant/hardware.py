"""The cell's hardware, apart from the plant's fidelity profile: the control period, the joint
encoders and the link-side joint torque sensors (``HARDWARE``: the paper's cell and today's
torque-controlled arms, by name).

A ``PlantProfile`` says how the simulated plant departs from the ideal one (grasp compliance,
mismatch, delay, sensor errors); a ``Hardware`` says what the controller runs on: how often it
samples, how finely its encoders resolve the joints and whether each joint has a link-side
torque sensor. ``applied(profile)`` puts the hardware's encoders into a profile that has
encoders (the realistic one), with their velocity low-pass timed by the period
(``VELOCITY_FILTER_PERIODS`` periods: 5 ms at 7 ms, as before); the ideal profile's exact
encoders stay exact. With ``joint_torque_sensing`` it gives the profile joint torque sensors:
``sensors.TorqueSensorNoise.realistic`` (σ 0.05 N m, 0.01 N m steps, seeded after the wrist
sensors) on a profile with sensor errors, exact ones on the ideal profile; the runtime then
closes its joint torque loop on them (``control.runtime_controller``, multiarm_runtime.h "Joint
torque sensing").

    paper    the paper's cell (§5): 7 ms, the PUMA 560's incremental motor encoders as the
             Unimate servo interface counts them: 173.92, 239.59, 149.18, 211.21, 199.79 and
             106.51 counts per degree for joints 1-6 (S. Graves, comp.robotics, "Puma 560
             encoders->degrees", 1990), i.e. 1.00e-4, 7.3e-5, 1.17e-4, 8.3e-5, 8.7e-5 and
             1.64e-4 rad per count: 1e-4 rad for every joint.
    modern   a torque-controlled arm of today (Franka Emika, KUKA LBR iiwa): 1 ms, absolute
             link-side encoders of about 1e-5 rad, and a link-side torque sensor in every joint
             (libfranka's ``tau_J``, the LBR iiwa's joint torque sensors), which the runtime
             uses to take the drives' friction out of the loop.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

VELOCITY_FILTER_PERIODS = 5.0 / 7.0
"""τ of the encoders' velocity low-pass in sample periods (5 ms at the paper's 7 ms,
``profile.REALISTIC_VELOCITY_FILTER``): the filter scales with the period so that it smooths
the same number of quantisation steps and lags the loop by the same phase at every period."""


def timed(profile, period: float):
    """``profile`` with its encoders' velocity low-pass timed by ``period``
    (``VELOCITY_FILTER_PERIODS`` periods) where it has a low-pass; unchanged otherwise."""
    enc = profile.encoders
    if enc is None or enc.filter_time <= 0:
        return profile
    return dataclasses.replace(
        profile, encoders=dataclasses.replace(enc, filter_time=VELOCITY_FILTER_PERIODS * period)
    )


def velocity_lag(profile, period: float) -> float:
    """s: the lag of ``profile``'s encoder velocity at low frequency, read at ``period``: half a
    period for the backward difference and τ for its backward-Euler low-pass
    y_k = y_{k−1} + α (x_k − y_{k−1}), α = T / (T + τ), whose group delay at zero frequency
    is T (1 − α) / α = τ; 0 with the plant's exact velocity or without encoders. What the
    runtime's ``u_lag`` is set to (``Gains.velocity_lag``)."""
    enc = profile.encoders
    if enc is None or enc.velocity != "difference":
        return 0.0
    return 0.5 * float(period) + float(enc.filter_time)


@dataclass(frozen=True)
class Hardware:
    """What the controller runs on (module docstring)."""

    name: str = "paper"
    period: float = 0.007
    """s: the control period (the runtime's dt, the gain rule's loops)."""
    encoder_resolution: float = 1.0e-4
    """rad (m for prismatic joints): the encoders' quantisation."""
    joint_torque_sensing: bool = False
    """A link-side torque sensor per joint, read by the runtime's joint torque loop."""

    def __post_init__(self):
        if not (self.period > 0.0 and self.period <= 0.1):
            raise ValueError(f"hardware period: (0, 0.1] s, got {self.period!r}")
        if not (self.encoder_resolution >= 0.0 and self.encoder_resolution <= 0.1):
            raise ValueError(f"encoder resolution: [0, 0.1] rad, got {self.encoder_resolution!r}")

    @property
    def velocity_filter(self) -> float:
        """s: τ of the encoders' velocity low-pass at this period."""
        return VELOCITY_FILTER_PERIODS * self.period

    def applied(self, profile):
        """``profile`` with this hardware's encoders (resolution and low-pass) where it has
        encoders, and its joint torque sensors (module docstring) or none."""
        from .sensors import TorqueSensorNoise

        jts = None
        if self.joint_torque_sensing:
            seed = 0 if profile.sensors is None else profile.sensors.seed + 1
            jts = (
                TorqueSensorNoise(seed=seed)
                if profile.sensors is None
                else TorqueSensorNoise.realistic(seed)
            )
        profile = dataclasses.replace(profile, joint_torque=jts)
        if profile.encoders is None:
            return profile
        enc = dataclasses.replace(profile.encoders, resolution=self.encoder_resolution)
        return timed(dataclasses.replace(profile, encoders=enc), self.period)

    def describe(self) -> dict:
        """A JSON-able record (metrics.json ``hardware``)."""
        return {
            "name": self.name,
            "period_s": self.period,
            "encoder_resolution_rad": self.encoder_resolution,
            "velocity_filter_s": self.velocity_filter,
            "joint_torque_sensing": self.joint_torque_sensing,
        }


HARDWARE: dict[str, Hardware] = {  # the keys are description.system.HARDWARE_NAMES
    "paper": Hardware("paper", 0.007, 1.0e-4, joint_torque_sensing=False),
    "modern": Hardware("modern", 0.001, 1.0e-5, joint_torque_sensing=True),
}
"""The named hardware (module docstring)."""


def hardware_by_name(name: str, **overrides) -> Hardware:
    """``HARDWARE[name]`` with fields overridden (a changed one renames it "<name>+custom"; an
    override equal to the named hardware's own value changes nothing)."""
    try:
        hw = HARDWARE[name]
    except KeyError:
        raise ValueError(f"unknown hardware {name!r}; known: {sorted(HARDWARE)}") from None
    overrides = {k: v for k, v in overrides.items() if v is not None and getattr(hw, k) != v}
    if not overrides:
        return hw
    return dataclasses.replace(hw, name=f"{name}+custom", **overrides)


__all__ = [
    "HARDWARE",
    "VELOCITY_FILTER_PERIODS",
    "Hardware",
    "hardware_by_name",
    "timed",
    "velocity_lag",
]
