"""PNG figures of a closed-loop run, after the paper's Fig. 4 (matplotlib, Agg backend).

``figure(result, scenario, path)`` draws one figure per experiment, six panels in three rows:
    motion along x | motion along z          the object's centre O_a, desired (dashed) and
                                             simulated (solid), m;
    contact force  | pose error              the environment's normal force F_n with the
                                             desired push (press, surface), or for ``track``
                                             the rotation about the fixed axis (deg); the
                                             position error (mm, position-controlled
                                             directions) and orientation error (deg);
    internal force | internal moment         the components of f_r,1 = f_b1 − f_br (world
                                             axes), N and N m; with r > 2 the magnitudes of
                                             the other pairs f_r,i dashed.
``compare`` (another result of the same scenario, e.g. force terms on) is drawn in grey in the
error and internal panels: the control experiment's figure shows both.
Shaded: the sliding interval (surface), the window of the press target (t ≥ 1 s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure

from .metrics import PRESS_SETTLED, SETTLING_BAND, contact_normals, desired_push
from .scenarios import Scenario, Surface

DPI = 80
MIN_SPAN = 2e-3
"""m: the smallest y-span of a motion panel."""
PRESS_BAND = 0.2
"""N: the press target's band, drawn dotted."""


def _errors(result: dict, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    p_err = result["p_a"] - result["z_d"][:, :3]
    n = contact_normals(scenario, result["p_e"])
    if n is not None:
        p_err = p_err - np.sum(p_err * n, axis=1, keepdims=True) * n
    ang = np.array(
        [
            np.linalg.norm(pin.log3(pin.exp3(d).T @ pin.exp3(a)))
            for a, d in zip(result["phi_a"], result["z_d"][:, 3:6], strict=True)
        ]
    )
    return 1e3 * np.linalg.norm(p_err, axis=1), np.degrees(ang)


def _yaw(phi: np.ndarray, axis: np.ndarray) -> np.ndarray:
    R0 = pin.exp3(phi[0])
    return np.degrees([float(pin.log3(pin.exp3(p) @ R0.T) @ axis) for p in phi])


def _shade(ax, scenario: Scenario, t_end: float) -> None:
    exp = scenario.experiment
    if isinstance(exp, Surface):
        ax.axvspan(exp.slide_start, exp.slide_start + exp.slide_time, color="0.92", zorder=0)
    elif scenario.environment is not None:
        ax.axvspan(PRESS_SETTLED, t_end, color="0.92", zorder=0)


def _motion_panels(ax_x, ax_z, t, result: dict, scenario: Scenario, labels) -> None:
    """O_a along x and z against the reference (and the surface under O_e)."""
    for ax, j, name in ((ax_x, 0, "x"), (ax_z, 2, "z")):
        ax.plot(t, result["z_d"][:, j], "k--", lw=1.0, label="desired")
        ax.plot(t, result["p_a"][:, j], "C0", lw=1.2, label=labels[0])
        ax.set_ylabel(f"{name} of O_a (m)")
        ax.set_title(f"motion along {name}", fontsize=10)
        lo = min(result["z_d"][:, j].min(), result["p_a"][:, j].min())
        hi = max(result["z_d"][:, j].max(), result["p_a"][:, j].max())
        if hi - lo < MIN_SPAN:  # no motion: do not magnify round-off
            mid = 0.5 * (hi + lo)
            ax.set_ylim(mid - MIN_SPAN / 2, mid + MIN_SPAN / 2)
    if scenario.environment is not None and isinstance(scenario.experiment, Surface):
        env = scenario.environment
        xs = result["p_e"][:, 0]
        surf = np.array([env.height(float(x)) for x in xs]) - (
            result["p_e"][:, 2] - result["p_a"][:, 2]
        )
        ax_z.plot(t, surf, "C2", lw=0.8, alpha=0.8, label="surface under O_e (shifted to O_a)")
    ax_x.legend(fontsize=8, loc="best")
    ax_z.legend(fontsize=8, loc="best")


def _contact_or_rotation_panel(ax_c, t, result: dict, scenario: Scenario, labels) -> None:
    """The contact force and its error band, or for the track the rotation about its axis."""
    if scenario.environment is not None:
        ax_c.plot(t, desired_push(scenario, t), "k--", lw=1.0, label="desired")
        ax_c.plot(t, result["contact_force"], "C3", lw=1.0, label="contact force F_n")
        ax_c.set_ylabel("N")
        ax_c.set_title("contact force", fontsize=10)
        band = SETTLING_BAND if isinstance(scenario.experiment, Surface) else PRESS_BAND
        err = result["contact_force"] - desired_push(scenario, t)
        tw = ax_c.twinx()
        tw.plot(t, err, color="0.45", lw=0.7, label="F_n - desired (right)")
        for b in (-band, band):
            tw.axhline(b, color="0.45", lw=0.7, ls=":")
        lim = max(4 * band, min(float(np.abs(err).max()) * 1.1, 40 * band))
        tw.set_ylim(-lim, lim)
        tw.set_ylabel(f"F_n - desired (N); dotted: ±{band:g} N", fontsize=8)
        tw.legend(fontsize=8, loc="center right")
    else:
        axis = np.asarray(
            getattr(scenario.experiment, "rotation_axis", (0.0, 0.0, 1.0)), dtype=float
        )
        axis = axis / np.linalg.norm(axis)
        ax_c.plot(t, _yaw(result["z_d"][:, 3:6], axis), "k--", lw=1.0, label="desired")
        ax_c.plot(t, _yaw(result["phi_a"], axis), "C0", lw=1.2, label=labels[0])
        ax_c.set_ylabel("deg")
        ax_c.set_title("rotation about the fixed axis", fontsize=10)
    ax_c.legend(fontsize=8, loc="best")


def _pose_error_panel(ax_e, t, result: dict, scenario: Scenario, compare, labels) -> None:
    """Position and orientation error (tangent plane with an environment)."""
    pe, oe = _errors(result, scenario)
    ax_e.plot(t, pe, "C0", lw=1.0, label="position error (mm)")
    ax_e.plot(t, oe * 10.0, "C1", lw=1.0, label="orientation error (0.1 deg)")
    if compare is not None:
        pe2, oe2 = _errors(compare, scenario)
        ax_e.plot(compare["t"], pe2, color="0.5", lw=0.8, ls=":", label=f"position, {labels[1]}")
    ax_e.set_ylabel("mm | 0.1 deg")
    ax_e.set_title(
        "pose error" + (" (tangent plane)" if scenario.environment is not None else ""), fontsize=10
    )
    ax_e.legend(fontsize=8, loc="best")


def _internal_wrench_panels(ax_f, ax_m, t, result: dict, compare, labels) -> None:
    """The internal force and moment, per component and, for r > 2, per further pair."""
    pairs = result["f_r"].shape[1] // 6  # r - 1
    for ax, start, unit, name in (
        (ax_f, 0, "N", "internal force f_r"),
        (ax_m, 3, "N m", "internal moment"),
    ):
        if compare is not None:
            nc = np.linalg.norm(compare["f_r"][:, start : start + 3], axis=1)
            ax.plot(compare["t"], nc, color="0.35", lw=1.0, label=f"|.|, {labels[1]}")
        for j, comp in enumerate("xyz"):
            ax.plot(t, result["f_r"][:, start + j], f"C{j}", lw=0.9, label=comp)
        for i in range(1, pairs):
            block = result["f_r"][:, 6 * i + start : 6 * i + start + 3]
            ax.plot(
                t,
                np.linalg.norm(block, axis=1),
                f"C{3 + i}",
                lw=0.8,
                ls="--",
                label=f"|f_b{i + 1} - f_b{pairs + 1}|",
            )
        ax.set_ylabel(unit)
        ax.set_title(name + f" (f_b1 - f_b{pairs + 1}, world axes)", fontsize=10)
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=8, loc="best", ncol=2)


def figure(
    result: dict,
    scenario: Scenario,
    path: str | Path,
    title: str | None = None,
    compare: dict | None = None,
    labels: tuple[str, str] = ("simulated", "force on"),
    dpi: int = DPI,
) -> Path:
    t = result["t"]
    fig = Figure(figsize=(10, 8.2))
    axes = fig.subplots(3, 2, sharex=True)
    (ax_x, ax_z), (ax_c, ax_e), (ax_f, ax_m) = axes
    for ax in axes.flat:
        _shade(ax, scenario, float(t[-1]))
        ax.grid(True, lw=0.4, alpha=0.6)
    _motion_panels(ax_x, ax_z, t, result, scenario, labels)
    _contact_or_rotation_panel(ax_c, t, result, scenario, labels)
    _pose_error_panel(ax_e, t, result, scenario, compare, labels)
    _internal_wrench_panels(ax_f, ax_m, t, result, compare, labels)
    fig.suptitle(title or scenario.name, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def track_path_figure(
    result: dict, path: str | Path, title: str = "track: path of O_a", dpi: int = DPI
) -> Path:
    """The x–z path of the object's centre (desired and simulated), for the track."""
    fig = Figure(figsize=(5, 4))
    ax = fig.subplots()
    ax.plot(result["z_d"][:, 0], result["z_d"][:, 2], "k--", lw=1.0, label="desired")
    ax.plot(result["p_a"][:, 0], result["p_a"][:, 2], "C0", lw=1.0, label="simulated")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.4)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


__all__ = ["figure", "track_path_figure"]
