"""What MuJoCo's compliant grasp really is: its soft weld's stiffness, measured in open loop.

One concept. The MuJoCo plant models the realistic profile's compliant grasp with MuJoCo's own
construct, a soft weld equality (``mujoco_plant.compliant_weld_solref``: the solref's time
constant set from the object's translational mode √(k_t/m_a) and ζ), not with the profile's
6D spring–damper (k_t, k_r): MuJoCo's soft constraints are springs in ACCELERATION space —
per constraint row the reference acceleration −b ṙ − k r, turned into a force through the
row's effective mass and the impedance d of solimp — so the weld's force stiffness is about
k m_eff d²/(1 − d) per row: proportional to the effective mass (hand and object), the same
time constant for the six rows (the rotational ones through ``torquescale``), and with
d = 0.9999 (``mjcf.DEFAULT_WELD_SOLIMP``) 10⁴ times the reference's. It cannot be set to a given
(k_t, k_r) pair per axis. ``weld_stiffness`` measures what it is: the arms locked (an
armature of 1e9 kg m² on every joint), gravity and friction off, a constant wrench on the
object along each world axis, the object's settled displacement; per hand k = F / (r δ).
Measured on the dual PUMA rod at the realistic profile: about 1.5e8–1.8e9 N/m and 3.7e5
N m/rad per hand against the profile's 1e6 N/m and 1e4 N m/rad; ×0.1 on the profile's
stiffness (the robustness grasp axis) moves it to 1e8–7e8 N/m: the MuJoCo grasp stays
near-rigid, which is why the grasp axis changes nothing there. The loop model
(``experiments.boundaries``) takes this measured stiffness for the MuJoCo plant.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

LOCK_ARMATURE = 1e9
"""kg m²: the armature that holds the arms still during the measurement."""
SETTLE_S = 4.0
"""s: simulated before the displacement is read (the weld's modes decay within 1.5 s)."""
FORCE_N, MOMENT_NM = 10.0, 1.0
"""The applied wrench's size (small: the weld's residual stays in solimp's linear range)."""


_MEASURED: dict = {}
"""(system path, grasp) → the measurement (a description's path names its file or preset)."""


def weld_stiffness(system, grasp) -> tuple[float, float]:
    """(k_t N/m, k_r N m/rad) per hand of the MuJoCo plant's compliant weld for the profile's
    ``grasp`` (a ``profile.GraspCompliance``; module docstring): the medians over the three
    world axes. Cached per system file and grasp (not for in-memory descriptions)."""
    key = (str(system.path), grasp)
    if system.path == "<memory>":
        return _measured(system, grasp)
    if key not in _MEASURED:
        _MEASURED[key] = _measured(system, grasp)
    return _MEASURED[key]


def _measured(system, grasp) -> tuple[float, float]:
    import pinocchio as pin

    from .mujoco_plant import mujoco_plant
    from .profile import PlantProfile

    quiet = dataclasses.replace(PlantProfile.realistic(), grasp=grasp, mismatch=None)
    plant = mujoco_plant(system, profile=quiet, friction=False, gravity=False)
    m, d = plant.model, plant.data
    m.dof_armature[: plant.n] = LOCK_ARMATURE
    theta = np.concatenate([mt.home for mt in system.arms])
    q, v = plant.state(theta, np.zeros(system.n))
    qpos, qvel = plant.to_mujoco(q, v)
    body = plant.obj_body
    k = np.zeros(6)
    for axis in range(6):
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        x0, R0 = d.xpos[body].copy(), d.xmat[body].reshape(3, 3).copy()
        w = np.zeros(6)
        w[axis] = FORCE_N if axis < 3 else MOMENT_NM
        d.xfrc_applied[body] = w
        for _ in range(int(round(SETTLE_S / m.opt.timestep))):
            mujoco.mj_step(m, d)
        moved = np.r_[d.xpos[body] - x0, pin.log3(d.xmat[body].reshape(3, 3) @ R0.T)]
        k[axis] = w[axis] / moved[axis] / system.r
    return float(np.median(k[:3])), float(np.median(k[3:]))


__all__ = ["weld_stiffness"]
