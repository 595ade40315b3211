"""Figures of merit of a closed-loop run and the issue's targets.

``compute(result, scenario)`` reads a ``run`` / ``closed_loop.simulate`` result (one row per
control sample, 7 ms) and returns a flat dict of floats:

    position_rms_mm, position_max_mm
        |p_a − p_d| of the object's centre, in the POSITION-CONTROLLED directions only: the
        whole vector for ``track``; for the contact experiments its component along the
        nominal contact normal (world z for the scale, the smooth sinusoid's normal at O_e's x)
        is removed, since that direction is force controlled (its position reference is only
        a feed-forward guess of the compression).
    orientation_rms_deg, orientation_max_deg
        the angle of R_dᵀ R_a.
    internal_force_rms_N, internal_force_max_N, internal_moment_rms_Nm, internal_moment_max_Nm
        |f_r| of the force and moment 3-blocks of the internal wrench
        (docs/model.md#generalised-coordinates
        f_r,i = f_bi − f_br at O_a, world axes, from the plant's constraint forces), over the
        whole run (all r − 1 blocks: root of the summed squares).
    contact_* (press, surface): e = F_n − F_d, F_n the environment's normal force on the
        object (``contact_force``), F_d the scenario's desired push at that time:
        press    contact_error_max_N / _mean_N over t ≥ ``PRESS_SETTLED`` (1 s);
        surface  contact_error_max_N / _rms_N / _mean_N while sliding (the slide's reference
                 interval), contact_error_stop_max_N over the last ``STOP_WINDOW`` s of the
                 final rest, contact_settling_s: time after the slide's end until |e| stays
                 within ``SETTLING_BAND`` N (0 if it already is), and
                 contact_lost_samples: samples with no contact once the push has ramped up.
    saturated_steps, damped_steps, faults: runtime flags (if the result has ``ctrl_status``);
    max_drift_position_m: the plant's largest constraint violation.

``targets(metrics, name, rough=False)`` lists the issue's targets (``Target``: name, value,
limit, passed) for an experiment name ("track", "press", "surface", "control").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..plant.environment import Scale, SinusoidalSurface
from .scenarios import Scenario, Surface

PRESS_SETTLED = 1.0
"""s: the ideal profile's press target holds from this time on."""
PRESS_HOLD = 1.5
"""s: the realistic profile's press targets (mean and RMS of the error) are taken from here."""
SETTLING_BAND = 0.5
"""N: the surface's settling band around the desired force."""
STOP_WINDOW = 1.0
"""s: the end of the final rest over which the settled error is taken."""
ROUGH_BOUND = 15.0
"""N: the bound the contact-force error must stay within on the rough surface (the
roughness' ±0.2 mm against k = 2e4 N/m alone is ±4 N; see the report)."""

SATURATED_BIT, DAMPED_BIT = 1, 2


@dataclass(frozen=True)
class Target:
    name: str
    value: float
    limit: float
    passed: bool
    text: str

    def row(self) -> str:
        if not np.isfinite(self.value):  # e.g. a run shorter than the target's window
            return f"  FAIL  {self.text:<52} {'not evaluated':>10}  (the run has no samples for it)"
        return (
            f"  {'PASS' if self.passed else 'FAIL'}  {self.text:<52} {self.value:10.4g}"
            f"  (limit {self.limit:g})"
        )


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


def block_norms(f_r: np.ndarray, start: int) -> np.ndarray:
    """|f| per sample over the 3-blocks start, start + 6, ... (force 0, moment 3)."""
    blocks = [f_r[:, j : j + 3] for j in range(start, f_r.shape[1], 6)]
    return np.sqrt(sum(np.sum(b * b, axis=1) for b in blocks))


def contact_normals(scenario: Scenario, p_e: np.ndarray) -> np.ndarray | None:
    """(K, 3) nominal normals at the contact points p_e (K, 3), or None without contact."""
    env = scenario.environment
    if isinstance(env, Scale):
        return np.tile([0.0, 0.0, 1.0], (len(p_e), 1))
    if isinstance(env, SinusoidalSurface):
        dh = np.array([env.profile(float(x), rough=False)[1] for x in p_e[:, 0]])
        n = np.column_stack([-dh, np.zeros_like(dh), np.ones_like(dh)])
        return n / np.linalg.norm(n, axis=1, keepdims=True)
    return None


def desired_push(scenario: Scenario, t: np.ndarray) -> np.ndarray:
    return np.array([scenario.experiment.push(float(x))[0] for x in t])


def compute(result: dict, scenario: Scenario) -> dict[str, float]:
    t = np.asarray(result["t"])
    p_err = result["p_a"] - result["z_d"][:, :3]
    normals = contact_normals(scenario, result["p_e"])
    if normals is not None:
        p_err = p_err - np.sum(p_err * normals, axis=1, keepdims=True) * normals
    pe = np.linalg.norm(p_err, axis=1)
    ang = np.array(
        [
            np.linalg.norm(pin.log3(pin.exp3(d).T @ pin.exp3(a)))
            for a, d in zip(result["phi_a"], result["z_d"][:, 3:6], strict=True)
        ]
    )
    fr, mr = block_norms(result["f_r"], 0), block_norms(result["f_r"], 3)
    m = {
        "duration_s": float(t[-1] + float(result["dt_ctrl"])) if t.size else 0.0,
        "position_rms_mm": 1e3 * _rms(pe),
        "position_max_mm": 1e3 * float(pe.max()),
        "orientation_rms_deg": float(np.degrees(_rms(ang))),
        "orientation_max_deg": float(np.degrees(ang.max())),
        "internal_force_rms_N": _rms(fr),
        "internal_force_max_N": float(fr.max()),
        "internal_moment_rms_Nm": _rms(mr),
        "internal_moment_max_Nm": float(mr.max()),
        "max_drift_position_m": float(result["max_drift_position"]),
    }
    exp = scenario.experiment
    if scenario.environment is not None:
        F = np.asarray(result["contact_force"])
        e = F - desired_push(scenario, t)
        if isinstance(exp, Surface):
            t_end = exp.slide_start + exp.slide_time
            sl = (t >= exp.slide_start) & (t <= t_end)
            after = t > t_end
            out = np.where(after & (np.abs(e) > SETTLING_BAND))[0]
            stop = t >= t[-1] - STOP_WINDOW
            m.update(
                contact_error_max_N=float(np.abs(e[sl]).max()) if sl.any() else np.nan,
                contact_error_rms_N=_rms(e[sl]),
                contact_error_mean_N=float(e[sl].mean()) if sl.any() else np.nan,
                contact_error_stop_max_N=float(np.abs(e[stop]).max()),
                contact_settling_s=float(t[out[-1]] + float(result["dt_ctrl"]) - t_end)
                if out.size
                else 0.0,
                contact_lost_samples=float(np.sum((F <= 0.0) & (t >= exp.settle + exp.ramp))),
            )
        else:
            w = t >= PRESS_SETTLED
            hold = t >= PRESS_HOLD
            m.update(
                contact_error_max_N=float(np.abs(e[w]).max()) if w.any() else np.nan,
                contact_error_mean_N=float(e[w].mean()) if w.any() else np.nan,
                contact_hold_mean_abs_N=float(abs(e[hold].mean())) if hold.any() else np.nan,
                contact_hold_rms_N=_rms(e[hold]) if hold.any() else np.nan,
                contact_lost_samples=float(np.sum((F <= 0.0) & (t >= exp.settle + exp.ramp))),
            )
    if "ctrl_status" in result:
        st = np.asarray(result["ctrl_status"], dtype=np.int64)
        m.update(
            saturated_steps=float(np.sum(st & SATURATED_BIT > 0)),
            damped_steps=float(np.sum(st & DAMPED_BIT > 0)),
            faults=float(result.get("faults", 0)),
        )
    return m


PROFILES = ("ideal", "realistic")


def targets(
    m: dict[str, float],
    name: str,
    rough: bool = False,
    profile: str = "ideal",
    limits: dict[str, float] | None = None,
) -> list[Target]:
    """The targets of experiment ``name`` on plant profile ``profile``; on the realistic profile
    ``limits`` (a system's ``[targets.<experiment>]``, ``SystemDescription.target_limits``)
    replace the default limit of the metrics they name (the text says "system's").

    ideal: the original targets of the exact rigid plant with perfect sensors (a reference).
    realistic (issue 12): track position RMS ≤ 1 mm, orientation RMS ≤ 0.2°, internal force
    RMS ≤ 1 N, internal moment RMS ≤ 0.1 N m (the plant's true internal wrench); press
    |mean(f) − 20 N| ≤ 0.3 N and RMS ≤ 0.5 N over the hold after 1.5 s; surface
    |f − 9.8 N| ≤ 1 N while sliding and settled at the stop; every run without faults or
    saturation. "control" has none of its own (its claim compares two runs: see
    ``force_terms_cut``).

    Long because the targets are a table, written out row by row per experiment and profile."""
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {PROFILES}, not {profile!r}")
    out = []
    own = dict(limits or {}) if profile == "realistic" else {}

    def add(key, limit, text):
        v = m.get(key, np.nan)
        if key in own:
            limit, text = float(own.pop(key)), f"{text} [system's]"
        out.append(Target(key, float(v), limit, bool(np.isfinite(v) and v <= limit), text))

    if profile == "realistic":
        if name == "track":
            add("position_rms_mm", 1.0, "position RMS error (mm)")
            add("orientation_rms_deg", 0.2, "orientation RMS error (deg)")
            add("internal_force_rms_N", 1.0, "internal force RMS (N)")
            add("internal_moment_rms_Nm", 0.1, "internal moment RMS (N m)")
        elif name == "press":
            add(
                "contact_hold_mean_abs_N",
                0.3,
                f"|mean contact force - 20 N| after {PRESS_HOLD:g} s (N)",
            )
            add(
                "contact_hold_rms_N", 0.5, f"RMS of contact force - 20 N after {PRESS_HOLD:g} s (N)"
            )
        elif name == "surface":
            add(
                "contact_error_max_N",
                1.0 if not rough else ROUGH_BOUND,
                "|contact force - 9.8 N| while sliding (N)",
            )
            add(
                "contact_error_stop_max_N",
                1.0,
                f"|contact force - 9.8 N|, last {STOP_WINDOW:g} s at rest (N)",
            )
        if name != "control":
            add("saturated_steps", 0.0, "saturated control steps")
            add("faults", 0.0, "runtime faults")
        return out

    if name == "track":
        add("position_rms_mm", 1.0, "position RMS error (mm)")
        add("orientation_rms_deg", 0.2, "orientation RMS error (deg)")
        add("internal_force_rms_N", 0.5, "internal force RMS (N)")
        add("internal_moment_rms_Nm", 0.05, "internal moment RMS (N m)")
    elif name == "press":
        add("contact_error_max_N", 0.2, f"|contact force - 20 N| after {PRESS_SETTLED:g} s (N)")
        add("internal_force_rms_N", 0.5, "internal force RMS (N)")
    elif name == "surface":
        if rough:
            add("contact_error_max_N", ROUGH_BOUND, "|contact force - 9.8 N| while sliding (N)")
            add(
                "contact_error_stop_max_N",
                SETTLING_BAND,
                f"|contact force - 9.8 N|, last {STOP_WINDOW:g} s at rest (N)",
            )
            add("contact_lost_samples", 0.0, "samples without contact")
        else:
            add("contact_error_max_N", 0.5, "|contact force - 9.8 N| while sliding (N)")
            add("internal_force_rms_N", 0.5, "internal force RMS (N)")
    if name != "control":
        add("saturated_steps", 0.0, "saturated control steps")
        add("faults", 0.0, "runtime faults")
    return out


def force_terms_cut(
    with_terms: dict[str, float], without_terms: dict[str, float], factor: float = 5.0
) -> Target:
    """The control experiment's claim: the force terms cut the internal force RMS of the track
    by at least ``factor``."""
    a, b = with_terms["internal_force_rms_N"], without_terms["internal_force_rms_N"]
    ratio = b / a if a > 0 else np.inf
    return Target(
        "force_terms_cut",
        float(ratio),
        factor,
        bool(ratio >= factor),
        f"internal force RMS without / with the force terms (>= {factor:g})",
    )


def format_metrics(m: dict[str, float]) -> str:
    return "\n".join(f"  {k:<28} {v:.5g}" for k, v in m.items())
