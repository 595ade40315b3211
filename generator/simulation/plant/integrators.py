"""Integration of the Pinocchio plant over one step with the torque held.

Integration (``integrator``)
    - "rk4" (default): classical fourth-order Runge–Kutta on (q, v); configurations of the
      stages are q ⊕ c·h·v_k with ``pin.integrate`` (the free-flyer on SE(3)), and the final
      configuration q ⊕ h/6 (v_1 + 2 v_2 + 2 v_3 + v_4). Four dynamics evaluations per step.
    - "euler": semi-implicit (symplectic) Euler, v ← v + h a(q, v), q ← q ⊕ h v. One evaluation.
    - "ros2" (compliant grasp only, its default): the two-stage linearly implicit Rosenbrock
      method ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999, SIAM J. Sci. Comput. 20(4)), γ = 1 +
      1/√2: (I − γhJ) k1 = F(y), (I − γhJ) k2 = F(y + h k1) − 2 k1, y ← y + h(3/2 k1 + 1/2 k2);
      second order for ANY matrix J (a W-method) and L-stable with the exact Jacobian. J is
      the grasp springs' and the friction's: [[0, I], [−M⁻¹K, −M⁻¹D]], K = Σ J_relᵀ diag(k_t,
      k_r) J_rel, D = Σ J_relᵀ diag(c_t, c_r) J_rel + ∂τ_fric/∂θ̇, J_rel = J_G − J_A the
      world-aligned frame Jacobians (the geometric stiffness of e_R and of the moving lever is
      left out; it only affects the error constant). One solve with M + γhD + γ²h²K per stage
      (eliminating k_q), two ABA evaluations per step. Stage configurations use ``pin.integrate``.
      W is refreshed every ``JACOBIAN_INTERVAL`` (1 ms) and reused in between.
      Step: ``profile.COMPLIANT_DT_PLANT`` = 0.1 ms (70 steps per 7 ms sample). The
      linearised grasp at the track's start (plant with the default mismatch) has oscillatory
      modes at 364 rad/s (object rotation across the rod) and 1096-1926 rad/s (ζ 0.15-0.26),
      an overdamped pair with a real eigenvalue −1328 s⁻¹ and the spin mode −1.67e5 s⁻¹. At
      0.1 ms: ωh ≤ 0.19, where ROS2 adds a numerical damping ratio ζ_num ≈ 4(ωh)³ = 0.024 to
      the fastest mode (0.004-0.008 to the 1100-1250 rad/s ones) and a phase error ≤ 4 %; the
      spin mode is damped (|R(−16.7)| = 0.05 per step). Measured, a torque step from rest
      (5 N m at arm 0's shoulder, 1 N m at arm 1's wrist, 30 ms): the wrist wrenches agree
      with ROS2 at 1/64 ms to 0.037 N (3 % of their 1.2 N change; 0.5 ms: 0.22 N, 0.25 ms:
      0.10 N, 0.05 ms: 0.011 N; the error is still in ROS2's pre-asymptotic, first-order-
      looking range for these modes) and the object's position to < 1e-7 m. Cost ≈ 2.5 s of
      wall time per simulated second on this machine.
    The torque is held constant over a step (the controller's zero-order hold spans whole steps).

"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

INTEGRATORS = ("rk4", "euler", "ros2")
ROS2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
JACOBIAN_INTERVAL = 1.0e-3
"""s: ROS2 refreshes its matrix W = M + γhD + γ²h²K (mass matrix and grasp Jacobians at the
step's start) at most this often; in between it reuses it (a W-method stays second order for
any W; W only has to capture the stiff grasp directions, which turn slowly)."""


def euler_step(plant, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float):
    """Semi-implicit Euler: v ← v + h a(q, v), q ← q ⊕ h v; sets ``plant.step_drift``."""
    a = plant.acceleration(q, v, tau)
    plant.step_drift = plant.last_drift()
    v_new = v + h * a
    return pin.integrate(plant.model, q, h * v_new), v_new


def rk4_step(plant, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float):
    """Classical RK4 on (q, v), the stage configurations by ``pin.integrate``; sets
    ``plant.step_drift``."""
    model = plant.model
    a1 = plant.acceleration(q, v, tau)
    plant.step_drift = plant.last_drift()
    v2 = v + 0.5 * h * a1
    a2 = plant.acceleration(pin.integrate(model, q, 0.5 * h * v), v2, tau)
    v3 = v + 0.5 * h * a2
    a3 = plant.acceleration(pin.integrate(model, q, 0.5 * h * v2), v3, tau)
    v4 = v + h * a3
    a4 = plant.acceleration(pin.integrate(model, q, h * v3), v4, tau)
    q_new = pin.integrate(model, q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
    v_new = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q_new, v_new


RK4_STABLE_STEP = 1.5
"""|λ h| a substep of ``rk4_substeps`` keeps (RK4's real-axis stability bound is 2.785)."""


def rk4_substeps(plant, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float) -> int:
    """RK4 substeps of a step h that keep the plant's fastest mode, the largest |λ| of
    ∂a/∂v at (q, v, τ) by finite differences, within ``RK4_STABLE_STEP``: 1 unless the step is
    too long for it. Why: the smooth Coulomb law's slope at rest, c / w, over a light distal
    link is a damping mode far faster than the grasp's (two xArm 7 holding a box: 1.5e4 s⁻¹ on
    the flanges' 1.3e-4 kg m², where every preset's fastest is the constraint stabilisation's
    200 s⁻¹); explicit RK4 at 1 ms amplifies it from an exact equilibrium."""
    a0 = plant.acceleration(q, v, tau)
    eps = 1e-6
    jac = np.empty((plant.nv, plant.nv))
    for k in range(plant.nv):
        dv = np.zeros(plant.nv)
        dv[k] = eps
        jac[:, k] = (plant.acceleration(q, v + dv, tau) - a0) / eps
    lam = float(np.max(np.abs(np.linalg.eigvals(jac))))
    return max(1, int(np.ceil(lam * h / RK4_STABLE_STEP)))


class Ros2:
    """ROS2 (module docstring) with its W⁻¹ cached for ``jacobian_interval`` seconds:
    W = M + γhD + γ²h²K, k_v = W⁻¹(M F_v − γh K F_q), k_q = F_q + γh k_v per stage.
    ``plant.stiff_terms(q, v)`` gives (M, K, D) at the step's start."""

    def __init__(self, jacobian_interval: float = JACOBIAN_INTERVAL):
        self.jacobian_interval = jacobian_interval
        self.cache = None

    def step(self, plant, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float):
        """One step; sets ``plant.step_drift``."""
        model, g = plant.model, ROS2_GAMMA
        cache = self.cache
        if cache is None or cache[0] != h or cache[1] * h >= self.jacobian_interval - 1e-12:
            M, K, D = plant.stiff_terms(q, v)
            cache = [h, 0, M, K, np.linalg.inv(M + (g * h) * D + (g * h) ** 2 * K)]
            self.cache = cache
        cache[1] += 1
        _, _, M, K, W_inv = cache
        a1 = plant.acceleration(q, v, tau)
        plant.step_drift = plant.last_drift()
        kv1 = W_inv @ (M @ a1 - (g * h) * (K @ v))
        kq1 = v + (g * h) * kv1
        q2, v2 = pin.integrate(model, q, h * kq1), v + h * kv1
        a2 = plant.acceleration(q2, v2, tau)
        fq2, fv2 = v2 - 2.0 * kq1, a2 - 2.0 * kv1
        kv2 = W_inv @ (M @ fv2 - (g * h) * (K @ fq2))
        kq2 = fq2 + (g * h) * kv2
        return (
            pin.integrate(model, q, h * (1.5 * kq1 + 0.5 * kq2)),
            v + h * (1.5 * kv1 + 0.5 * kv2),
        )
