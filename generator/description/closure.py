"""Closing a partial system: the homes, or the bases, at which every grasp closes
(``multiarm close``).

A grasp closes when the object pose an arm implies, base · FK(θ) · grasp, is the object pose
(docs/model.md#frames). ``solve_homes`` keeps the bases and solves each arm's inverse
kinematics for the hand pose T_h = base⁻¹ · T_a · grasp⁻¹ (T_a the file's ``[object] pose``);
``place_bases`` keeps the homes and moves each base to T_a · grasp⁻¹ · FK(θ)⁻¹. Both work on the
description alone (numpy kinematics, no model, no Pinocchio).

A solved home must be regular and clear of the joint limits, so that the model, its inverse and
the sampled states of ``multiarm check`` (object moved up to 5 cm and 10° from home) stay
usable around it: every joint at least ``required_margins`` inside its limits and the hand
Jacobian's smallest singular value at least ``MIN_CONDITIONING`` times its largest. Among the
seeded starts that meet both, the best-conditioned home is kept.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np

from . import inverse_kinematics as ik
from .arm import ArmDescription
from .fields import DescriptionError
from .kinematics import hand_pose
from .self_motion import best_conditioned, conditioning
from .spatial import matrix_rpy, transform
from .system import ArmMount, PartialSystem, object_pose_through, pose_mismatch

STARTS = 24
"""Random starts per arm (besides the file's home, when it gives one): a six-joint arm has up to
eight (sixteen, counting wrist flips within ±2π limits) postures for one hand pose, and 24
uniform starts find the well-conditioned ones of the arms tried (PUMA 560, UR5, Panda)."""
CONVERGED = 1e-10
"""Pose error (m / rad) below which a start counts as reaching the grasp: 100 × the inverse
kinematics' stopping tolerance, 1e-4 × the loader's closure tolerance (1e-6)."""
LIMIT_MARGIN = np.radians(10.0)
"""Clearance of a revolute joint from its limits: the object's 10° excursions in ``multiarm
check`` turn the joints by about as much. A joint whose range is under 4 × this needs only a
quarter of its range."""
PRISMATIC_MARGIN = 0.1
"""Clearance of a prismatic joint from its limits, as a fraction of its travel (a length
margin would need a scale the description does not give)."""
MIN_CONDITIONING = 0.05
"""Smallest singular value of the hand Jacobian over its largest, at least: the hand-picked
homes of the presets have 0.12 to 0.13; below 0.05, J⁻¹ amplifies a hand twist error 20 × more
in its worst direction than in its best, and a 10° excursion can reach the singularity."""


class UnreachableGrasp(DescriptionError):
    """No start puts the hand at its grasp within the joint limits, or only a singular or
    limit-bound posture does."""


@dataclass(frozen=True)
class ArmClosure:
    """How one arm was closed."""

    home: np.ndarray
    """Its home (rad or m)."""
    base: np.ndarray
    """(4, 4) its base pose in Σ0."""
    solved: str
    """What was solved for this arm: "home", "base" or "" (kept as written)."""
    conditioning: float
    """Smallest over largest singular value of the hand Jacobian at home."""
    margin: float
    """Smallest clearance of a joint from its limits at home, as a fraction of the required
    margin (≥ 1 for a solved home)."""
    note: str = ""
    """Where the home came from ("from the file's home", "best of 24 starts")."""


def criteria(min_conditioning: float = MIN_CONDITIONING) -> str:
    """The acceptance criteria of a solved home, in words (for the written file's header)."""
    return (
        f"every joint >= {np.degrees(LIMIT_MARGIN):g} deg (a quarter of a shorter range; "
        f"{PRISMATIC_MARGIN:g} of a prismatic travel) inside its limits and "
        f"sigma_min/sigma_max of the hand Jacobian >= {min_conditioning:g}"
    )


def required_margins(arm: ArmDescription) -> np.ndarray:
    """Per joint, the clearance from its limits a solved home must keep (rad or m; 0 for a
    prismatic joint without limits)."""
    span = arm.upper - arm.lower
    return np.array(
        [
            min(LIMIT_MARGIN, s / 4)
            if j.kind == "revolute"
            else (PRISMATIC_MARGIN * s if np.isfinite(s) else 0.0)
            for j, s in zip(arm.joints, span, strict=True)
        ]
    )


def clearances(arm: ArmDescription, q: np.ndarray) -> np.ndarray:
    """Per joint, the distance from q to the nearer limit (rad or m; inf without limits)."""
    return np.minimum(q - arm.lower, arm.upper - q)


def nearest_limit(arm: ArmDescription, q: np.ndarray) -> str:
    """ "<joint> is <clearance> from a limit" for the joint of q nearest a limit."""
    clear = clearances(arm, q)
    j = int(np.argmin(clear))
    if arm.joints[j].kind == "revolute":
        return f"{arm.joints[j].name} is {np.degrees(clear[j]):.1f} deg from a limit"
    return f"{arm.joints[j].name} is {clear[j]:.4f} m from a limit"


def margin(arm: ArmDescription, q: np.ndarray) -> float:
    """min over joints of (clearance from the nearer limit) / (required margin)."""
    need = required_margins(arm)
    c = clearances(arm, q)
    return float(np.min([ci / ni if ni > 0 else np.inf for ci, ni in zip(c, need, strict=True)]))


def wrap_to_middle(arm: ArmDescription, q: np.ndarray) -> np.ndarray:
    """Each revolute joint turned by whole turns to the equivalent angle, within its limits,
    nearest the middle of its range (0 without limits): the same hand pose, more clearance."""
    out = np.array(q, dtype=float)
    for k, j in enumerate(arm.joints):
        if j.kind != "revolute":
            continue
        mid = 0.5 * (j.lower + j.upper) if np.isfinite(j.lower + j.upper) else 0.0
        turns = out[k] + 2 * np.pi * np.arange(-3, 4)
        turns = turns[(turns >= j.lower) & (turns <= j.upper)]
        out[k] = turns[np.argmin(np.abs(turns - mid))]
    return out


def inferred_object_pose(partial: PartialSystem) -> np.ndarray | None:
    """The object pose the guessed homes imply, when the file gives no ``[object] pose`` but
    every arm a home: the positions' mean and the chordal mean of the rotations (the rotation
    nearest their sum, by SVD); None otherwise. The homes then need only be near their grasps:
    ``solve_homes`` refines each onto this pose."""
    system = partial.system
    if system.object_pose is not None or not all(partial.given_home):
        return None
    poses = [object_pose_through(m, m.home) for m in system.arms]
    u, _, vt = np.linalg.svd(sum(p[:3, :3] for p in poses))
    rotation = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    return transform(rotation, np.mean([p[:3, 3] for p in poses], axis=0))


def with_object_pose(partial: PartialSystem, pose: np.ndarray) -> PartialSystem:
    """``partial`` with ``[object] pose`` set to ``pose`` (its system and its tables, so that
    the closed file writes it)."""
    data = copy.deepcopy(partial.data)
    data["object"]["pose"] = {
        "xyz": [round(float(x), 9) + 0.0 for x in pose[:3, 3]],  # + 0.0: no "-0.0"
        "rpy": [round(float(a), 9) + 0.0 for a in np.degrees(matrix_rpy(pose[:3, :3]))],
    }
    system = dataclasses.replace(partial.system, object_pose=pose)
    return dataclasses.replace(partial, system=system, data=data)


def inferred_line(partial: PartialSystem) -> str:
    """The closed file's header line for a pose ``with_object_pose`` wrote from the homes."""
    pose = partial.data["object"]["pose"]
    return (
        "[object] pose inferred from the guessed homes (the file gives none): the mean of the "
        f"object poses they imply, xyz {pose['xyz']} m, rpy {pose['rpy']} deg"
    )


def solve_homes(
    partial: PartialSystem,
    seed: int = 0,
    starts: int = STARTS,
    min_conditioning: float = MIN_CONDITIONING,
) -> tuple[ArmClosure, ...]:
    """Each arm's home for its grasp at ``[object] pose``, bases kept.

    An arm whose file gives a home is solved from it, and keeps that posture when the result
    meets the criteria (module docstring); otherwise, and for arms without a home, the
    best-conditioned home that meets them among ``starts`` uniform random starts (seeded by
    (seed, arm index)) is kept; ``min_conditioning`` is the criteria's σ_min / σ_max. Raises
    UnreachableGrasp naming the arm when none does (near a singularity: with the base move
    that helps most, ``base_hint``)."""
    system = partial.system
    T_a = system.object_pose
    if T_a is None:
        raise DescriptionError(
            system.path,
            "object.pose",
            "missing: solving the homes needs the object pose in Σ0 at home, "
            "pose = { xyz = [...], rpy = [...] }, or a guessed home for every arm (the pose "
            "is then inferred), or keep the homes and use --place-bases",
        )
    out = []
    for k, mount in enumerate(system.arms):
        target = np.linalg.solve(mount.base, T_a @ np.linalg.inv(mount.grasp))
        hint = mount.home if partial.given_home[k] else None
        rng = np.random.default_rng((seed, k))
        out.append(
            _solve_arm(system.path, k, mount, target, T_a, hint, rng, starts, min_conditioning)
        )
    return tuple(out)


def _solve_arm(
    path, k, mount: ArmMount, target, T_a, hint, rng, starts, min_cond=MIN_CONDITIONING
) -> ArmClosure:
    arm = mount.arm
    runs = []
    if hint is not None:
        runs.append(ik.solve(arm, target, hint))
        closure = _candidate(mount, runs[0], "from the file's home", target)
        if closure is not None and _acceptable(closure, min_cond):
            return closure
    runs += [ik.solve(arm, target, ik.random_configuration(arm, rng)) for _ in range(starts)]
    note = f"best-conditioned of {starts} seeded starts"
    found = [c for c in (_candidate(mount, s, note, target) for s in runs) if c is not None]
    good = [c for c in found if _acceptable(c, min_cond)]
    if good:
        return max(good, key=lambda c: c.conditioning)
    if found:
        best = max(found, key=lambda c: min(c.conditioning / min_cond, c.margin))
        hint_text = base_hint(mount, T_a, best) if best.conditioning < min_cond else ""
        raise UnreachableGrasp(
            path,
            f"arms[{k}].grasp",
            f"arm {k} ({arm.name}) reaches its grasp only near a singularity or a joint "
            f"limit: the best of {len(runs)} starts has sigma_min/sigma_max "
            f"{best.conditioning:.3g} (needs >= {min_cond:g}) and "
            f"{nearest_limit(arm, best.home)} (needs {np.degrees(LIMIT_MARGIN):g} deg)" + hint_text,
        )
    best = min(runs, key=lambda s: s.error)
    dp, angle = pose_mismatch(mount.base @ hand_pose(arm, best.q) @ mount.grasp, T_a)
    distance = float(np.linalg.norm(target[:3, 3] - ik.shoulder(arm)))
    reach = ik.max_reach(arm)
    where = "beyond" if distance > reach else "within"
    raise UnreachableGrasp(
        path,
        f"arms[{k}].grasp",
        f"arm {k} ({arm.name}) cannot reach its grasp: residual {dp * 1e3:.1f} mm, "
        f"{np.degrees(angle):.1f} deg at best over {len(runs)} starts; the hand would be "
        f"{distance:.3f} m from the shoulder, {where} its maximum reach of {reach:.3f} m",
    )


def _candidate(
    mount: ArmMount, solution: ik.Solution, note: str, target: np.ndarray
) -> ArmClosure | None:
    """The closure of a converged inverse-kinematics run, None if it did not converge. A
    redundant arm's posture is moved along its self-motion to the best-conditioned one clear of
    the limits (``self_motion``), when it starts clear of them."""
    if solution.error > CONVERGED:
        return None
    arm = mount.arm
    q = wrap_to_middle(arm, solution.q)
    if arm.n > 6 and margin(arm, q) >= 1.0:
        q = best_conditioned(arm, q, target, lambda x: margin(arm, x) >= 1.0, CONVERGED)
        note += ", then along its self-motion"
    return ArmClosure(
        home=q,
        base=mount.base,
        solved="home",
        conditioning=conditioning(mount.arm, q),
        margin=margin(mount.arm, q),
        note=note,
    )


def _acceptable(c: ArmClosure, min_cond: float = MIN_CONDITIONING) -> bool:
    return c.margin >= 1.0 and c.conditioning >= min_cond


BASE_STEP = 0.1
"""m: the base moves ``base_hint`` tries, along each world axis."""


def base_hint(mount: ArmMount, T_a: np.ndarray, best: ArmClosure) -> str:
    """ "; moving the base …" — the move of ±BASE_STEP along a world axis that raises the hand
    Jacobian's σ_min / σ_max the most at a home solved from ``best``'s (empty when none helps):
    which way a near-singular grasp wants its base."""
    found = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            base = mount.base.copy()
            base[axis, 3] += sign * BASE_STEP
            target = np.linalg.solve(base, T_a @ np.linalg.inv(mount.grasp))
            c = _candidate(mount, ik.solve(mount.arm, target, best.home), "", target)
            if c is not None and c.margin >= 1.0:
                found.append((c.conditioning, axis, sign))
    if not found or max(found)[0] <= best.conditioning:
        return ""
    cond, axis, sign = max(found)
    return (
        f"; moving its base {sign * BASE_STEP * 100:+g} cm along {'xyz'[axis]} (Σ0) raises it "
        f"to {cond:.3g}"
    )


def place_bases(partial: PartialSystem) -> tuple[ArmClosure, ...]:
    """The homes kept, each base moved to T_a · grasp⁻¹ · FK(home)⁻¹ (docs/model.md#frames):
    T_a is ``[object] pose`` when given (every base moves), otherwise the pose arm 0 implies
    (arm 0's base stays). Every home must be given."""
    system = partial.system
    for k, given in enumerate(partial.given_home):
        if not given:
            raise DescriptionError(
                system.path,
                f"arms[{k}].home",
                "missing: --place-bases keeps every arm's home and moves its base "
                "(give each home, or solve them without --place-bases)",
            )
    arm0 = system.arms[0]
    T_a = system.object_pose
    keep_first = T_a is None
    if keep_first:
        T_a = object_pose_through(arm0, arm0.home)
    out = []
    for k, m in enumerate(system.arms):
        kept = keep_first and k == 0
        base = (
            m.base
            if kept
            else T_a @ np.linalg.inv(m.grasp) @ np.linalg.inv(hand_pose(m.arm, m.home))
        )
        out.append(
            ArmClosure(
                home=m.home,
                base=base,
                solved="" if kept else "base",
                conditioning=conditioning(m.arm, m.home),
                margin=margin(m.arm, m.home),
                note="it fixes the object pose" if kept else "",
            )
        )
    return tuple(out)
