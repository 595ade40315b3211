"""The MuJoCo plant's wrist sensors: the hands' wrenches on the object after a forward solve.

Wrist sensors (``measure``)
    f_h,i = hand i's wrench on the object, at O_hi, hand axes: [R_hiᵀ F; R_hiᵀ (M_a + (O_a −
    O_hi) × F)], where [F; M_a] is the wrench at O_a in world axes:
    - weld: the generalised force of weld i's constraint rows on the object's free joint,
      (efc_J[rows, object dofs])ᵀ efc_force[rows] (``jacobian="dense"``) — the free joint's
      translational part is the world force at O_a, its rotational part the moment about O_a
      in the object's body axes (rotated to world). This reads MuJoCo's constraint force
      without depending on its weld row convention (torquescale, rotation residual);
    - compliant: the spring–damper wrench (F_i, M_i).
    ``Measurement.acceleration`` is MuJoCo's qacc with the object's linear part rotated to
    body axes: [θ̈; R_aᵀ a_a; ω̇ in body axes] (a_a the acceleration of O_a) — not Pinocchio's
    spatial acceleration; nothing in the loop reads it.
    Noise, bias, delay and quantisation are not the plant's (the loop applies them).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .interface import cross3


def weld_wrenches(d: mujoco.MjData, r: int, n: int, nv: int, R_a: np.ndarray) -> np.ndarray:
    """(r, 6) hand i's wrench on the object at O_a, world axes, from weld i's constraint rows
    (``jacobian="dense"``): the generalised force on the object's free joint (module
    docstring)."""
    f_b = np.zeros((r, 6))
    nefc = d.nefc
    types = d.efc_type[:nefc]
    ids = d.efc_id[:nefc]
    J = d.efc_J[: nefc * nv].reshape(nefc, nv)
    force = d.efc_force[:nefc]
    for i in range(r):
        rows = np.flatnonzero((types == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (ids == i))
        gen = J[rows][:, n : n + 6].T @ force[rows]
        f_b[i, :3], f_b[i, 3:] = gen[:3], R_a @ gen[3:]
    return f_b


def hand_wrenches(
    d: mujoco.MjData, hand_sites: list, f_b: np.ndarray, o_a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(f_h (6r,), f_h world (r, 6)): the wrenches f_b at O_a referred to each hand site O_hi,
    in hand axes and in world axes."""
    r = len(hand_sites)
    f_h, f_hw = np.zeros(6 * r), np.zeros((r, 6))
    for i, sh in enumerate(hand_sites):
        Rh, oh = d.site_xmat[sh].reshape(3, 3), d.site_xpos[sh]
        F = f_b[i, :3]
        M_h = f_b[i, 3:] + cross3(o_a - oh, F)
        f_hw[i] = np.concatenate([F, M_h])
        f_h[6 * i : 6 * i + 6] = np.concatenate([Rh.T @ F, Rh.T @ M_h])
    return f_h, f_hw
