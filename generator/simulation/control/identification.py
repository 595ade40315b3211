"""What a run does before its experiment starts, as a cell's operator would: zero the wrist
sensors, then identify the payload.

1. Tare (``RuntimeController.tare``): readings with nothing grasped (bias + noise), expected
   wrench zero, averaged by the runtime into ``f_h_bias``.
2. Payload identification (``identify_payload``): the object held at rest in ``POSES`` — the
   experiment's start pose and that pose turned by ±``TILT`` about world x and y — so gravity
   takes five directions in Σa (the runtime needs ≥ 2 non-parallel ones for the centre of mass);
   ``SAMPLES_PER_POSE`` readings per pose are fed to the runtime's ``ctrl_payload_add`` with the
   quantised encoder angles, and ``ctrl_payload_end`` writes the estimated mass and centre of mass
   into the controller's ``payload`` (the inertia kept in shape, scaled with the mass: static
   wrenches cannot see it).

The plant is the run's own plant (the cell's ``make_plant``: its true, perturbed object; for a
compliant grasp the static sag); each pose is its static equilibrium under the plant's hold
torque, which is what the controller holding still converges to: internal wrenches do not enter
the identification (it uses the sum of the hands' wrenches on the object), so how the weight is
shared does not matter.
The sensors are built from the profile with the run's seed, so bias and noise are the run's.
"""

from __future__ import annotations

import numpy as np

from ...description import spatial
from ...reference.closed_chain import InverseKinematicsError, state_from_object

TARE_SAMPLES = 200
"""Readings averaged by the tare (1.4 s at 7 ms): the bias estimate's error is σ/√200, 0.035 N
for σ = 0.5 N."""
TILT = np.radians(15.0)
"""Tilt of the identification poses about world x and y (rad)."""
SAMPLES_PER_POSE = 40
"""Readings per pose (0.28 s at 7 ms): σ 0.5 N noise averages to 0.08 N per pose."""


def identification_poses(T0: np.ndarray, tilt: float = TILT) -> list[np.ndarray]:
    """The start pose and four tilted copies (about world x and y through O_a)."""
    poses = [np.asarray(T0, dtype=float)]
    for axis in (spatial.rot_x, spatial.rot_y):
        for sign in (1.0, -1.0):
            T = poses[0].copy()
            T[:3, :3] = axis(sign * tilt) @ poses[0][:3, :3]
            poses.append(T)
    return poses


def identify_payload(
    ctrl,
    scenario,
    plant_,
    true_object,
    sensors,
    quantise=np.asarray,
    samples_per_pose: int = SAMPLES_PER_POSE,
) -> dict:
    """Identify the payload with the controller ``ctrl`` (a
    ``runtime_controller.RuntimeController``) on the run's plant ``plant_`` (a
    ``plant.interface.PlantInterface`` without environment, built by the cell), reading the run's
    ``sensors`` (``plant.sensors.ForceSensors``) and the encoders' angles (``quantise(theta)``: the
    run's encoder quantisation, or exact). Poses whose inverse kinematics fails are skipped. Returns
    the runtime's estimate (``Controller.payload_end``: rc, mass, com, condition, rank, samples,
    residuals) plus the poses used and the true mass and centre of mass of the plant's object
    ``true_object``, for the report."""
    system = scenario.system
    rt = ctrl.ctrl
    rt.payload_begin()
    used = 0
    for T in identification_poses(scenario.T0):
        try:
            theta = state_from_object(system, T, np.zeros(6)).q
        except InverseKinematicsError:
            continue
        q, v = plant_.state(theta, np.zeros(system.n))
        f_true = plant_.measure(q, v, plant_.hold_torque(theta)).f_h
        theta_read = quantise(theta)
        for f in sensors.samples(f_true, samples_per_pose):
            rc = rt.payload_add(theta_read, f)
            if rc != 0:
                raise RuntimeError(f"payload identification: sample refused (code {rc})")
        used += 1
    out = rt.payload_end()
    out.update(
        poses=used,
        true_mass=float(true_object.mass),
        true_com=np.asarray(true_object.com, dtype=float),
    )
    return out
