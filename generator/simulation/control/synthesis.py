"""Gains synthesised from the whole cell's loop model, for any system and control period.

One concept: a search over the law's gains on ``cell_model.CellLoop`` (every arm, the grasp
springs, the object, the observer, the filters and the delay at the period and profile given),
constrained by the margins of every loop (``cell_margins``: GM ≥ ``GM_MIN_DB`` and PM ≥
``PM_MIN_DEG`` on every joint channel, the loop broken at each joint of each arm in turn, each
carrying the position, internal and contact feedback together, and on every one of the
internal channels of the law, each hand's internal motion per axis, ``CONSTRAINED``) and
scored by the predicted
RMS of what the targets measure under the profile's disturbances
(``cell_margins.noise_rms``: internal force and moment, object position and orientation, each
as a fraction of its target; the largest counts), the loop driven along the experiment's
reference and its model error (the links', the payload's residual) included when a path is
given (``tracking``), read at the ``P95`` quantile of that error's draws.

The law's e_u compares the measured velocity with the reference delayed as the encoders'
estimate is (``Gains.velocity_lag``, the runtime's ``u_lag``, from ``plant.hardware.velocity_lag``:
half a period and the velocity low-pass's τ). Without it K_d reads the estimate's lag as an
error and the soft pose gains the floors allow trail the circle by K_d τ u̇_d / K_p (UR10 pair,
7 ms, full track: 1.01 mm, with it 0.64 mm).

The search (``synthesise``), the structure of the law kept from the profile's table (S_e, S_i,
the contact feedforward, the anti-windup clamp, the null-space posture term of ``gain_rule``):
    for every observer cutoff in ``DOB_HZ`` and wrist filter in ``WRIST_HZ``, one loop
    after the other (each sized with the ones before it in the loop, the later ones off):
        position  K_p = ω_n², K_d = 2 ζ ω_n (ζ = ``ZETA``, both blocks), ω_n the largest of
                  ``POSITION_WN`` with which every channel meets the margins (bisection:
                  the margins fall with ω_n), then it and the two grid steps below it;
        internal  the pair (K_f, K_i) = s · ``INTERNAL_BASE``, s the largest of
                  ``INTERNAL_SCALES`` keeping every channel's margins (the most
                  rejection of the wrench's disturbances the margins allow);
        contact   (press, surface) K_v = κ M (M the damped mass
                  of ``force_loop.damped_mass``) for κ in ``CONTACT_KV_PER_KG``, each with
                  the largest K_f of ``CONTACT_KF`` keeping them, no integral; the best of
                  them goes on (trying every contact candidate with every pose integral
                  took 20-30 min per press cell; this takes 3-5 min);
        pose integral  K_iz = ω_i K_p for each ω_i of ``POSE_INTEGRAL_WI`` (0: none) whose
                  candidate keeps the margins: it removes the static error the identified
                  payload's residual leaves (``payload_residual``), at a phase cost near
                  the pose loop's crossover, and the score decides;
    and the candidate meeting every margin with the smallest score wins (with a path, the
    score is read at the ``P95`` quantile of the model error's draws). When no candidate
    meets every margin, the one whose worst shortfall (in dB and degrees, each against its
    floor) is smallest is returned with ``met`` False and the failing channels named.
The result's margins are read on ``force_loop.THETA`` (the search uses the coarser
``cell_margins.SEARCH_THETA``), worst per kind (joint, position, contact, internal).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from ..plant.hardware import velocity_lag
from . import cell_margins as cmg
from . import force_loop as fl
from .cell_model import cell_loop
from .force_loop import damped_mass
from .gains import Gains
from .loop_model import CellDirections, Operating, cell_directions

GM_MIN_DB = 6.0
"""dB: every channel's gain margin floor."""
PM_MIN_DEG = 45.0
"""deg: every channel's phase margin floor (position too)."""
DOB_HZ = (0.0, 0.5, 1.0, 2.0, 3.0)
"""Hz: the observer cutoffs tried (0: off)."""
WRIST_HZ = (5.0, 10.0, 20.0)
"""Hz: the wrist filter cutoffs tried."""
ZETA = 1.0
"""The pose PD's damping ratio."""
POSITION_WN = tuple(round(4.0 * 2.0 ** (k / 4.0), 3) for k in range(17))
"""rad/s: ω_n tried, 4 … 64 in quarter-octave steps."""
INTERNAL_BASE = ((0.1, 0.0), (30.0, 5.0))
"""((K_f force, moment), (K_i force, moment)) at s = 1: the realistic table's pair."""
INTERNAL_SCALES = tuple(2.0 ** (k / 2.0) for k in range(4, -9, -1))
"""s tried for the internal pair: 4 … 1/16 in 3 dB steps (the largest meeting the internal
channels' margins is taken: the margins fall as s grows, so by bisection)."""
SCALES_UP = INTERNAL_SCALES[::-1]
POSE_INTEGRAL_WI = (0.0, 0.5, 1.0, 2.0)
"""rad/s: the pose integral's corners ω_i = K_iz / K_p tried (its slowest pole near −ω_i: a
second at 0.5 rad/s; at 4 rad/s, a quarter of the UR10 pair's ω_n, it cost 10° of the internal
channel's phase, measured on the cell model)."""
CONTACT_KF = (0.05, 0.1, 0.2, 0.4)
"""K_f tried on the contact force (–)."""
CONTACT_KV_PER_KG = (0.0, 1.0, 2.0, 4.0, 8.0)
"""s⁻¹: K_v / M tried (the table's 300 N s/m on the dual PUMA's 38 kg is 7.8)."""
TARGETS = {"force": 1.0, "moment": 0.1, "position": 1e-3, "orientation": math.radians(0.2)}
"""The RMS targets the score divides by (the track's table: N, N m, m, rad)."""
FIELDS = (
    "kp",
    "kd",
    "kf",
    "ki",
    "kv",
    "kf_internal",
    "ki_internal",
    "kv_internal",
    "ki_z",
    "filter_hz",
    "dob_hz",
    "velocity_lag",
)
"""The gains the synthesis chooses (``velocity_lag`` it sets to the encoders' lag, not
searched; the rest of ``Gains`` is the law's structure: selection, anti-windup, the null-space
posture term)."""
CONSTRAINED = ("joint", "internal")
"""The kinds of channel the floors hold on: every joint, and each hand's internal motion in the
law's coordinates (the joint channels alone let an internal loop ring at 18°: on the runs the
UR10 pair's internal moment 0.089-0.105 N m where the model said 0.094, the dual Panda's
0.133-0.150 against 0.087). The object's law channels are coupled to the internal ones through
the hands' inertias (``cell_margins``) and stay reported: holding them too, no candidate of the
UR10 pair meets 45° at 7 ms (40° at ω_n 4 rad/s)."""
P95 = 0.95
"""The quantile of the model error's draws (the links' mismatch, the payload's residual) the
score reads and ``predicted_p95`` reports: the targets hold over seeds (five in the seed
table, whose worst is about their 85th percentile), not on average. Scored by the expectation
(the previous version), the UR10 pair + Jaco's synthesis predicted 0.088 N m of internal moment
(0.104 at this quantile) and ran at 0.105 N m on the worst of five seeds."""
CONTACT_TARGET = 0.5
"""N: the press's contact-force RMS target, in the score of a pushing experiment."""


@dataclass(frozen=True)
class Synthesis:
    """What ``synthesise`` found for one system, experiment, profile and period."""

    gains: Gains
    met: bool
    """Whether every channel meets GM ≥ ``GM_MIN_DB`` and PM ≥ ``PM_MIN_DEG``."""
    margins: dict
    """The worst ``force_loop.Margins`` per kind of channel: the joint channels ("joint") and
    the law's ("position", "contact", "internal"; only the internal ones are held to the
    floors, ``CONSTRAINED``)."""
    channels: dict
    """Per channel (joint and law) its ``force_loop.Margins``."""
    predicted: cmg.NoiseResponse
    score: float
    period: float
    failing: tuple = ()
    """The channels short of a floor (empty when ``met``)."""
    evaluated: int = 0
    """Candidates whose margins were computed."""
    search: list = field(default_factory=list, repr=False)
    """Per (observer, filter): the position ω_n found and the best candidate's score."""
    predicted_p95: cmg.NoiseResponse | None = None
    """With a path: the prediction with the tracking term at the ``P95`` quantile of the
    model error's draws (what the score reads; ``predicted`` is their expectation)."""

    def record(self) -> dict:
        """JSON-able."""

        def m(x: fl.Margins) -> dict:
            return {
                "gm_db": x.gm_db if math.isfinite(x.gm_db) else None,
                "pm_deg": x.pm_deg if math.isfinite(x.pm_deg) else None,
                "w_pc": x.w_pc if math.isfinite(x.w_pc) else None,
                "w_gc": x.w_gc if math.isfinite(x.w_gc) else None,
                "radius": x.radius,
            }

        g = self.gains
        return {
            "met": self.met,
            "period_s": self.period,
            "gains": {k: getattr(g, k) for k in FIELDS},
            "margins": {k: m(v) for k, v in self.margins.items()},
            "channels": {k: m(v) for k, v in self.channels.items()},
            "predicted_rms": dataclasses.asdict(self.predicted),
            **(
                {"predicted_rms_p95": dataclasses.asdict(self.predicted_p95)}
                if self.predicted_p95 is not None
                else {}
            ),
            "score": self.score,
            "failing": list(self.failing),
            "evaluated": self.evaluated,
        }


def _shortfall(ms: dict) -> float:
    """The worst channel's distance below its floors (dB + deg/10; 0 when all meet; inf for
    an unstable loop)."""
    worst = 0.0
    for x in ms.values():
        if x.radius >= 1.0 - 1e-9:
            return math.inf
        worst = max(worst, max(0.0, GM_MIN_DB - x.gm_db) + max(0.0, PM_MIN_DEG - x.pm_deg) / 10)
    return worst


class _Evaluator:
    """Margins and scores of candidate gains on one cell (one operating point)."""

    def __init__(self, system, cd: CellDirections, op: Operating, dist: cmg.Disturbances):
        self.system, self.cd, self.op, self.dist = system, cd, op, dist
        self.scored = dist if dist.path is None else dataclasses.replace(dist, quantile=P95)
        self.count = 0
        self._last: tuple[Gains, object] | None = None
        self._channels: dict = {}
        self._ranked: dict = {}

    def loop(self, g: Gains):
        """The cell's loop with ``g``; the last one kept (a candidate's margins, then its
        score, then its law-coordinate margins use the same loop: built and probed once)."""
        if self._last is None or self._last[0] != g:
            self._last = (g, cell_loop(self.system, g, self.op, cd=self.cd))
        return self._last[1]

    def channels(self, g: Gains, theta=cmg.SEARCH_THETA) -> tuple[dict, dict]:
        """(every joint channel's margins, every law channel's); kept per candidate on the
        search grid (a bisection's last candidate is the one the search then scores)."""
        key = (g, id(theta))  # the module-level grids (SEARCH_THETA, force_loop.THETA)
        if key not in self._channels:
            self.count += 1
            c = self.loop(g)
            self._channels[key] = (
                cmg.channel_margins(c, theta=theta),
                cmg.channel_margins(c, theta=theta, basis="law"),
            )
        return self._channels[key]

    def margins(self, g: Gains, theta=cmg.SEARCH_THETA) -> dict:
        """The margins the floors hold on (``CONSTRAINED``): every joint channel's and every
        internal law channel's."""
        return _constrained(*self.channels(g, theta))

    def meets(self, g: Gains) -> bool:
        return _shortfall(self.margins(g)) == 0.0

    def ranked(self, g: Gains) -> tuple[float, float]:
        """(the worst shortfall below the floors, the score: inf unless every floor is met):
        the search's order, kept per candidate (a press candidate is ranked among its
        contact gains, then again against the best)."""
        if g not in self._ranked:
            short = _shortfall(self.margins(g))
            self._ranked[g] = (short, self.score(g)[0] if short == 0.0 else math.inf)
        return self._ranked[g]

    def score(self, g: Gains) -> tuple[float, cmg.NoiseResponse]:
        c = self.loop(g)
        if not c.stable():
            return math.inf, cmg.NoiseResponse(math.inf, math.inf, math.inf, math.inf)
        nr = cmg.noise_rms(c, self.scored)
        targets = dict(TARGETS, contact=CONTACT_TARGET) if c.environment else TARGETS
        return nr.score(targets), nr


def _constrained(joint: dict, law: dict) -> dict:
    return {**joint, **{k: v for k, v in law.items() if k.split()[0] in CONSTRAINED}}


def _largest(values, ok) -> int | None:
    """The index of the largest of ascending ``values`` with ok(value) (bisection: ok holds
    below some point and fails above it); None when it fails at the smallest."""
    lo, hi = 0, len(values) - 1
    if not ok(values[lo]):
        return None
    if ok(values[hi]):
        return hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(values[mid]):
            lo = mid
        else:
            hi = mid
    return lo


def _position(g: Gains, wn: float) -> Gains:
    return dataclasses.replace(g, kp=(wn * wn,) * 2, kd=(2.0 * ZETA * wn,) * 2)


def _internal(g: Gains, s: float) -> Gains:
    (kf_t, kf_r), (ki_t, ki_r) = INTERNAL_BASE
    return dataclasses.replace(
        g, kf_internal=(kf_t * s, kf_r * s), ki_internal=(ki_t * s, ki_r * s)
    )


def synthesise(
    system,
    experiment: str,
    profile,
    period: float,
    start: Gains,
    path=None,
) -> Synthesis:
    """The synthesis (module docstring) for ``experiment`` on ``system`` under ``profile`` (a
    compliant one, timed to ``period`` as ``plant.hardware.timed`` does); ``start`` the gains
    whose structure is kept (``gain_rule.derive(..., checked=False)``'s: the rule without its
    step 4); ``path`` the experiment's ``tracking.ReferencePath`` (the score's tracking term;
    None: the cell scored held at home)."""
    # e_u against the reference delayed as the estimated velocity is (runtime u_lag)
    g0 = dataclasses.replace(start, velocity_lag=velocity_lag(profile, period))
    cd = cell_directions(system)
    dist = cmg.Disturbances.of_profile(profile, system, cd.cell, path=path, X=cd.X)
    ev = _Evaluator(system, cd, Operating.of_profile(profile, period), dist)
    pushing = any(x == 0 for x in g0.s_e)
    mass = damped_mass(cd.cell)
    best, best_key, search = None, None, []
    for dob in DOB_HZ:
        for fh in WRIST_HZ:
            # position first with the force terms off (they are sized on it next)
            g = _internal(dataclasses.replace(g0, dob_hz=dob, filter_hz=fh), 0.0)
            if pushing:
                g = dataclasses.replace(g, kf=(0.0, 0.0), ki=(0.0, 0.0), kv=(0.0, 0.0))
            i = _largest(POSITION_WN, lambda w, g=g: ev.meets(_position(g, w)))
            top = 0 if i is None else i
            row = {
                "dob_hz": dob,
                "filter_hz": fh,
                "wn": POSITION_WN[top] if i is not None else None,
            }
            for j in range(top, max(-1, top - 3), -1):
                gp = _position(g, POSITION_WN[j])
                k = _largest(SCALES_UP, lambda s, gp=gp: ev.meets(_internal(gp, s)))
                if k is None:
                    continue
                gi = _internal(gp, SCALES_UP[k])
                if pushing:  # the contact gains first, then the pose integral on the best
                    contact = min(_contacts(gi, mass, ev), key=ev.ranked)
                    candidates = _pose_integrals(contact, ev)
                else:
                    candidates = _pose_integrals(gi, ev)
                for gc in candidates:
                    if best_key is None or ev.ranked(gc) < best_key:
                        best, best_key = gc, ev.ranked(gc)
                        row["score"] = best_key[1]
            search.append(row)
    if best is None:  # no internal pair met the margins anywhere: the gentlest candidate
        best = _internal(_position(g0, POSITION_WN[0]), SCALES_UP[0])
    return _result(best, ev, period, search)


def _pose_integrals(g: Gains, ev: _Evaluator) -> list[Gains]:
    """``g`` and, per ω_i of ``POSE_INTEGRAL_WI`` > 0, it with K_iz = ω_i K_p where that keeps
    every channel's margins."""
    out = [g]
    for wi in POSE_INTEGRAL_WI:
        if wi > 0.0:
            gz = dataclasses.replace(g, ki_z=tuple(float(f"{wi * kp:.4g}") for kp in g.kp))
            if ev.meets(gz):
                out.append(gz)
    return out


def _contacts(g: Gains, mass: float, ev: _Evaluator) -> list[Gains]:
    """Per K_v of the grid the largest K_f keeping every channel's margins."""
    out = []
    for kv in CONTACT_KV_PER_KG:

        def with_kf(kf: float, kv=kv) -> Gains:
            kv_ns = float(f"{kv * mass:.2g}") if kv > 0 else 0.0
            return dataclasses.replace(g, kf=(kf, 0.0), ki=(0.0, 0.0), kv=(kv_ns, 0.0))

        k = _largest(CONTACT_KF, lambda kf: ev.meets(with_kf(kf)))
        if k is not None:
            out.append(with_kf(CONTACT_KF[k]))
    return out or [g]


def _result(g: Gains, ev: _Evaluator, period: float, search: list) -> Synthesis:
    joint, law = ev.channels(g, fl.THETA)  # every law kind reported, the internal held
    ms = _constrained(joint, law)
    short = {k: v for k, v in ms.items() if _shortfall({k: v}) > 0.0}
    sc, scored = ev.score(g)
    nr, p95 = scored, None
    if ev.dist.path is not None:  # scored at P95: the expectation beside it
        nr, p95 = cmg.noise_rms(ev.loop(g), ev.dist), scored
    note = g.note + " [synthesised: cell_model, GM 6 dB / PM 45 deg per joint and law loop]"
    return Synthesis(
        dataclasses.replace(g, note=note),
        met=not short,
        margins={"joint": cmg.by_kind(ms)["joint"], **cmg.by_kind(law)},
        channels=ms,
        predicted=nr,
        score=sc,
        period=period,
        failing=tuple(sorted(short)),
        evaluated=ev.count,
        search=search,
        predicted_p95=p95,
    )


__all__ = [
    "DOB_HZ",
    "FIELDS",
    "GM_MIN_DB",
    "PM_MIN_DEG",
    "POSE_INTEGRAL_WI",
    "POSITION_WN",
    "Synthesis",
    "TARGETS",
    "WRIST_HZ",
    "synthesise",
]
