"""``multiarm check``: the multi-arm model against Pinocchio at random consistent states.

Three groups of quantities, each as the maximum relative error over the states
(|ours − Pinocchio|∞ / max(1, |Pinocchio|∞)):

* per arm, in Σ0: hand position, J_i, J̇_iθ̇_i, D_i, E_i (Pinocchio per-arm models);
* statics (5): Jᵀ [f_a; f_r] against Σ J_iᵀ f_hi with Pinocchio's frame Jacobians;
* dynamics (6): the model's forward dynamics ``closed_chain_dynamics`` (equation (6) with
  s_r ≡ 0 for six-joint arms, the full constrained dynamics for redundant ones) against
  Pinocchio's ``constraintDynamics`` of the closed chain (object acceleration, and f_r from the
  hand wrenches of each arm's own dynamics), without and with a contact wrench f_e;
* the control step: ``measure``'s step terms and ``control`` with x_p = [ṡ_a; 0] and
  x_f = [f_e; f_r] taken from Pinocchio's closed-chain solution must give back the torque
  that produced it, τ = H u̇ + L + Jᵀ J_e h (what the runtime computes every period); for
  redundant arms σ is Pinocchio's θ̈ (its null-space part is what (6) leaves free);
* the same with a payload that is not the description's (``alternate_payload``: other mass,
  an offset centre of mass, a rotated inertia), given to the model's ``payload`` inputs and
  built into a second Pinocchio closed chain: (6) through H and L, the sensor map (h from
  Pinocchio's wrist wrenches) and the control step. This is what shows the run-time payload
  input is wired, the offset terms of docs/model.md#object-dynamics included.

The closed chain's reference is Pinocchio's free-flyer object tied to each hand, unless the
object is so light against the arms that the free-flyer's mass matrix costs the reference the
digits the check tolerates (``reference_chain``: a 1 g bead of 4e-13 kg m² puts its condition
number near 1e13 and the reference off by 1e-3, while the model is smooth in the inertia to 1e-12);
then the object is a body of arm 0's last link and the other hands are tied to it
(``ClosedChain(welded=True)``, which agrees with the free-flyer to 1e-11 where both are sound).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from ..description.spatial import rpy_matrix
from ..description.system import ObjectDescription, SystemDescription
from ..model import grasp_matrices as gm
from ..model.accuracy import relative_error, worse
from ..model.symbolic_system import SymbolicSystem, SystemModelOptions
from .closed_chain import ClosedChain, InverseKinematicsError, random_state
from .models import ArmReference

TOLERANCE = {"per-arm": 1e-10, "statics": 1e-10, "dynamics": 1e-8}
"""Per-arm terms and statics are a few thousand double operations (~1e-13); (6) adds a linear
solve with the closed chain's conditioning (~1e3 here) and Pinocchio's proximal iterations, so
1e-8."""

QUANTITIES = [
    ("p_h", "per-arm"),
    ("J_h", "per-arm"),
    ("Jdot_qdot_h", "per-arm"),
    ("D", "per-arm"),
    ("E", "per-arm"),
    ("statics J^T f", "statics"),
    ("sdot_a", "dynamics"),
    ("f_r", "dynamics"),
    ("sdot_a with f_e", "dynamics"),
    ("f_r with f_e", "dynamics"),
    ("control tau", "dynamics"),
    ("control tau with f_e", "dynamics"),
    ("sdot_a, payload", "dynamics"),
    ("f_r, payload", "dynamics"),
    ("h from f_h, payload", "dynamics"),
    ("control tau, payload", "dynamics"),
]
"""The last four use ``alternate_payload`` (and a contact wrench f_e)."""


MAX_TRIES = 20
"""Draws per state: a random object pose whose inverse kinematics does not converge (near the
reach limit, or landing outside the joint limits) is redrawn, up to this many times in all."""


class SamplingError(RuntimeError):
    """No consistent state in MAX_TRIES draws (every inverse kinematics failed)."""


FREE_FLYER = "the object as a free-flyer tied to each hand"
WELDED = (
    "the object welded to arm 0's hand, the others tied to it (an object this light would cost "
    "the free-flyer's mass matrix the checked digits)"
)


class CheckErrors(dict):
    """``check_system``'s result: quantity -> maximum relative error (None: not computed, which
    is only right for a quantity in ``not_applicable``), ``redrawn``, how many sampled states
    were drawn again because their inverse kinematics failed, and ``reference``, the closed
    chain's formulation (``reference_chain``)."""

    redrawn: int = 0
    not_applicable: frozenset[str] = frozenset()
    reference: str = FREE_FLYER


REFERENCE_DIGITS = 1e-2
"""The free-flyer reference is used while eps · cond(its mass matrix at home) is below this
fraction of the dynamics tolerance: its round-off then stays two digits under what is checked."""


def reference_chain(system: SystemDescription, rotors: bool) -> ClosedChain:
    """Pinocchio's closed chain for the check: the free-flyer object, or the object welded to
    arm 0 when the free-flyer's conditioning would lose the tolerance's digits (module
    docstring)."""
    chain = ClosedChain(system, rotors=rotors)
    home = np.concatenate([np.asarray(m.home, dtype=float) for m in system.arms])
    q, _, _, _ = chain.full_state(home, np.zeros(system.n))
    kappa = np.linalg.cond(pin.crba(chain.model, chain.data, q))
    if np.finfo(float).eps * kappa <= REFERENCE_DIGITS * TOLERANCE["dynamics"]:
        return chain
    return ClosedChain(system, rotors=rotors, welded=True)


def draw_state(system: SystemDescription, rng, null_speed: float, max_tries: int = MAX_TRIES):
    """``random_state`` redrawn while its inverse kinematics fails: (state, redraws). Raises
    SamplingError (one line naming the system and the last failure) after ``max_tries``."""
    last = "max_tries < 1"
    for tries in range(max_tries):
        try:
            return random_state(system, rng, null_speed=null_speed), tries
        except InverseKinematicsError as exc:
            last = " ".join(str(exc).split())
    raise SamplingError(
        f"{system.name}: no consistent random state in {max_tries} draws, the inverse "
        f"kinematics failed every time (last: {last})"
    )


def alternate_payload(system: SystemDescription) -> np.ndarray:
    """A payload (PAYLOAD_LAYOUT) unlike the description's in every parameter: mass × 1.3, the
    centre of mass moved by (6, −4, 3) % of the longest stick (in Σa), the inertia rotated by
    rpy (0.2, −0.3, 0.4) rad (so it has products), scaled by 1.3 and given 5 % of its trace
    isotropically (still positive definite and within the triangle inequality)."""
    obj = system.object
    stick = max(float(np.linalg.norm(m.grasp[:3, 3])) for m in system.arms)
    rot = rpy_matrix(0.2, -0.3, 0.4)
    i_body = np.asarray(obj.inertia, dtype=float)
    inertia = 1.3 * rot @ i_body @ rot.T + 0.05 * np.trace(i_body) * np.eye(3)
    com = np.asarray(obj.com, dtype=float) + stick * np.array([0.06, -0.04, 0.03])
    return ObjectDescription(
        mass=1.3 * obj.mass, inertia=0.5 * (inertia + inertia.T), com=com
    ).payload()


def with_payload(system: SystemDescription, payload) -> SystemDescription:
    """The description with its object replaced by ``payload``'s (for the Pinocchio oracle)."""
    return dataclasses.replace(system, object=ObjectDescription.from_payload(payload))


def _block_diag(blocks):
    n = sum(b.shape[0] for b in blocks)
    m = sum(b.shape[1] for b in blocks)
    out = np.zeros((n, m))
    i = j = 0
    for b in blocks:
        out[i : i + b.shape[0], j : j + b.shape[1]] = b
        i, j = i + b.shape[0], j + b.shape[1]
    return out


class _PinocchioArms:
    """Per-arm Pinocchio references, world-aligned through each base."""

    def __init__(self, system: SystemDescription, options: SystemModelOptions):
        self.system = system
        self.refs = [
            ArmReference(m.arm, system.base_gravity(i), options.rotors)
            for i, m in enumerate(system.arms)
        ]
        self.friction, self.width = options.friction, options.smooth_width

    def terms(self, theta, dtheta):
        p, j, jd, d, e = [], [], [], [], []
        for mount, ref, q, qd in zip(
            self.system.arms,
            self.refs,
            self.system.split(theta),
            self.system.split(dtheta),
            strict=True,
        ):
            rb, pb = mount.base[:3, :3], mount.base[:3, 3]
            rot6 = _block_diag([rb, rb])
            p.append(rb @ ref.fk(q)[:3, 3] + pb)
            j.append(rot6 @ ref.jacobian(q))
            jd.append(rot6 @ ref.Jdot_qdot(q, qd))
            d.append(ref.mass_matrix(q))
            e.append(ref.bias(q, qd, self.friction, self.width))
        return dict(
            p_h=np.concatenate(p),
            J_h=_block_diag(j),
            Jdot_qdot_h=np.concatenate(jd),
            D=_block_diag(d),
            E=np.concatenate(e),
        )

    def sticks(self, theta):
        """l_hi = R_hi · (grasp translation), world axes, from Pinocchio's hand poses."""
        out = []
        for mount, ref, q in zip(
            self.system.arms, self.refs, self.system.split(theta), strict=True
        ):
            r_h = mount.base[:3, :3] @ ref.fk(q)[:3, :3]
            out.append(r_h @ mount.grasp[:3, 3])
        return out


def _internal_force(hand_wrenches, sticks):
    """f_r from hand wrenches: f_bi = D_bi f_hi (moment moved to O_a), f_r,i = f_bi − f_br."""
    f_b = [
        np.concatenate([f[:3], f[3:] - np.cross(l, f[:3])])
        for f, l in zip(hand_wrenches, sticks, strict=True)
    ]
    return np.concatenate([fb - f_b[-1] for fb in f_b[:-1]]) if len(f_b) > 1 else np.zeros(0)


def check_system(
    system: SystemDescription,
    samples: int = 20,
    seed: int = 0,
    options: SystemModelOptions | None = None,
    model=None,
    max_tries: int = MAX_TRIES,
) -> CheckErrors:
    """Maximum relative error of each quantity (see QUANTITIES) over ``samples`` random
    consistent states. ``model`` defaults to the symbolic model; any object with the same
    callables (e.g. the compiled generated C) can be checked instead. ``options`` default to
    ``SystemModelOptions()``. A state whose inverse kinematics fails is redrawn (``draw_state``,
    at most ``max_tries`` draws per state; the result's ``redrawn`` counts the redraws).

    Long because each quantity's Pinocchio computation sits beside the model's, in one loop over the
    same random states; a reader compares them line by line."""
    if samples < 1:
        raise ValueError(f"samples must be >= 1 (got {samples}): zero states check nothing")
    options = SystemModelOptions() if options is None else options
    model = SymbolicSystem(system, options) if model is None else model
    arms = _PinocchioArms(system, options)
    chain = reference_chain(system, options.rotors)
    payload = alternate_payload(system)
    chain_p = reference_chain(with_payload(system, payload), options.rotors)
    rng = np.random.default_rng(seed)
    u_mat = gm.numeric(gm.U(system.r))
    redundant = any(m.arm.n > 6 for m in system.arms)
    worst = CheckErrors({name: None for name, _ in QUANTITIES})
    worst.reference = WELDED if chain.welded or chain_p.welded else FREE_FLYER
    if system.r == 1:  # one arm: no internal force exists to compare
        worst.not_applicable = frozenset(k for k, _ in QUANTITIES if k.startswith("f_r"))
    for _ in range(samples):
        state, redraws = draw_state(system, rng, 0.3 if redundant else 0.0, max_tries)
        worst.redrawn += redraws
        th, dth = state.q, state.qd
        ours = dict(
            zip(
                ("p_h", "J_h", "Jdot_qdot_h", "D", "E"),
                (np.array(x) for x in model.arm_terms(th, dth)),
                strict=True,
            )
        )
        ref = arms.terms(th, dth)
        for k in ours:
            _worse(worst, k, relative_error(ours[k].reshape(ref[k].shape), ref[k]))
        # statics (5)
        f = rng.normal(scale=10.0, size=6 * system.r)
        q_b = u_mat @ f
        f_h = [
            np.concatenate(
                [
                    q_b[6 * i : 6 * i + 3],
                    q_b[6 * i + 3 : 6 * i + 6] + np.cross(l, q_b[6 * i : 6 * i + 3]),
                ]
            )
            for i, l in enumerate(arms.sticks(th))
        ]
        tau_ref = ref["J_h"].T @ np.concatenate(f_h)
        _worse(worst, "statics J^T f", relative_error(np.array(model.J(th)).T @ f, tau_ref))
        # dynamics (6)
        tau = ref["E"] + rng.normal(scale=10.0, size=system.n)
        terms = np.array(model.measure(th, dth, np.zeros(6 * system.r), np.zeros(6))[5]).ravel()
        for suffix, f_e in (("", None), (" with f_e", rng.normal(scale=5.0, size=6))):
            pin_dyn = chain.forward_dynamics(th, dth, tau, f_e)
            sigma = pin_dyn.qdd if redundant else np.zeros(system.n)
            dyn = model.closed_chain_dynamics(th, dth, tau, f_e)
            sdot_a, f_r = dyn.sdot_a, dyn.f_r
            f_r_ref = _internal_force(pin_dyn.hand_wrenches, arms.sticks(th))
            _worse(worst, "sdot_a" + suffix, relative_error(sdot_a, pin_dyn.sdot_a))
            if system.r > 1:
                _worse(worst, "f_r" + suffix, relative_error(f_r, f_r_ref))
            # the control step reproduces τ from Pinocchio's motion and wrenches
            x_p = np.concatenate([pin_dyn.sdot_a, np.zeros(6 * (system.r - 1))])
            x_f = np.concatenate([np.zeros(6) if f_e is None else f_e, f_r_ref])
            tau_law = sum(np.array(t).ravel() for t in model.control(terms, sigma, x_p, x_f))
            _worse(worst, "control tau" + suffix, relative_error(tau_law, tau))
        # the same with the alternate payload, against the chain built with it
        f_e = rng.normal(scale=5.0, size=6)
        pin_dyn = chain_p.forward_dynamics(th, dth, tau, f_e)
        sigma = pin_dyn.qdd if redundant else np.zeros(system.n)
        dyn = model.closed_chain_dynamics(th, dth, tau, f_e, payload=payload)
        sdot_a, f_r = dyn.sdot_a, dyn.f_r
        f_r_ref = _internal_force(pin_dyn.hand_wrenches, arms.sticks(th))
        _worse(worst, "sdot_a, payload", relative_error(sdot_a, pin_dyn.sdot_a))
        if system.r > 1:
            _worse(worst, "f_r, payload", relative_error(f_r, f_r_ref))
        f_hand = []
        for i in range(system.r):
            r_h = chain_p.hand_pose(th, i)[:3, :3]
            w = pin_dyn.hand_wrenches[i]
            f_hand.append(np.concatenate([r_h.T @ w[:3], r_h.T @ w[3:]]))
        h = np.asarray(
            model.sensor(th, dth, np.concatenate(f_hand), pin_dyn.sdot_a, payload)[0], dtype=float
        ).ravel()
        _worse(worst, "h from f_h, payload", relative_error(h, np.concatenate([f_e, f_r_ref])))
        x_p = np.concatenate([pin_dyn.sdot_a, np.zeros(6 * (system.r - 1))])
        x_f = np.concatenate([f_e, f_r_ref])
        tau_law = sum(
            np.asarray(t, dtype=float).ravel()
            for t in model.control(terms, sigma, x_p, x_f, payload)
        )
        _worse(worst, "control tau, payload", relative_error(tau_law, tau))
    return worst


def _worse(worst: dict, key: str, error: float) -> None:
    old = worst[key]
    worst[key] = float(error) if old is None else worse(old, error)


def passed(errors: CheckErrors) -> bool:
    """Every applicable quantity computed and within its tolerance."""
    group = dict(QUANTITIES)
    skip = getattr(errors, "not_applicable", frozenset())
    return all(
        e is not None and e <= TOLERANCE[group[k]] for k, e in errors.items() if k not in skip
    )


def table(system: SystemDescription, errors: dict, samples: int) -> str:
    group = dict(QUANTITIES)
    redrawn = getattr(errors, "redrawn", 0)
    lines = [
        f"{system.name}: r = {system.r}, n = {system.n}; maximum relative error against "
        f"Pinocchio over {samples} random consistent states",
        f"  states redrawn because their inverse kinematics failed: {redrawn}",
        f"  closed-chain reference: {getattr(errors, 'reference', FREE_FLYER)}",
        f"  {'quantity':<21} {'error':>9} {'tolerance':>9}",
    ]
    skip = getattr(errors, "not_applicable", frozenset())
    for k, e in errors.items():
        tol = TOLERANCE[group[k]]
        if k in skip:
            lines.append(f"  {k:<21} {'—':>9} {tol:>9.0e} n/a (r = 1: no internal force)")
        elif e is None:
            lines.append(f"  {k:<21} {'—':>9} {tol:>9.0e} FAIL (not computed)")
        else:
            lines.append(f"  {k:<21} {e:>9.1e} {tol:>9.0e} {'ok' if e <= tol else 'FAIL'}")
    return "\n".join(lines)
