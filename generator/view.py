"""``multiarm view``: a picture of a system at home, to see what a description says.

Drawn with matplotlib (3D axes, ``draw``): every arm as the polyline through its base, its
joint frames' origins and its hand (the description's own forward kinematics,
``kinematics.joint_frames``), the base and hand frames, the object frame Σa at home with the
virtual sticks O_a → O_hi (the grasps), the contact frame Σe, and the object as the polygon of
its hands. Frames are drawn x red, y green, z blue; O_a is a magenta dot (``OBJECT_COLOUR``) so
that a test can find it in the picture. ``save`` writes the PNG atomically, marked as ours, and
never over a file multiarm did not write unless ``force``. ``animate`` draws the same at the
joint angles of a run, FPS frames per simulated second, as a GIF (``simulate --video``).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .description.kinematics import hand_pose, joint_frames
from .description.spatial import transform
from .description.system import SystemDescription
from .extras import require
from .files import check_ours, replace_atomically

OBJECT_COLOUR = "#ff00ff"
"""O_a's dot: a colour nothing else in the picture uses."""
SOFTWARE = "multiarm view"
"""The PNG's Software text: what marks a picture as ours."""
AXES_RGB = ("#d62728", "#2ca02c", "#1f77b4")


@dataclass(frozen=True)
class Scene:
    """The points of the picture, in Σ0 (m): what ``draw`` draws, and what a test checks."""

    chains: list[np.ndarray]
    """Per arm, (k, 3): base origin, every joint frame's origin, the hand origin."""
    bases: list[np.ndarray]
    """Per arm, its (4, 4) base pose."""
    hands: list[np.ndarray]
    """Per arm, its (4, 4) hand pose at home."""
    object_pose: np.ndarray
    """(4, 4) Σa at home (as arm 0 holds it)."""
    contact_pose: np.ndarray
    """(4, 4) Σe at home."""

    @property
    def points(self) -> np.ndarray:
        return np.vstack([*self.chains, self.object_pose[:3, 3][None], self.contact_pose[:3, 3]])


def scene(system: SystemDescription, theta: np.ndarray | None = None) -> Scene:
    """The system at joint angles ``theta`` (n,), default its home (module docstring); Σa as
    arm 0 holds it."""
    q = system.split(np.asarray(theta, dtype=float)) if theta is not None else None
    chains, hands = [], []
    for k, m in enumerate(system.arms):
        qk = m.home if q is None else q[k]
        frames = [m.base @ f for f in joint_frames(m.arm, qk)]
        hand = m.base @ hand_pose(m.arm, qk)
        chains.append(np.array([m.base[:3, 3], *(f[:3, 3] for f in frames), hand[:3, 3]]))
        hands.append(hand)
    t_a = hands[0] @ system.arms[0].grasp
    c = system.contact
    t_e = t_a @ transform(c.rotation, c.point)
    return Scene(chains, [m.base for m in system.arms], hands, t_a, t_e)


def _frame(ax, pose: np.ndarray, size: float, width: float = 1.5) -> None:
    o = pose[:3, 3]
    for k in range(3):
        tip = o + size * pose[:3, k]
        ax.plot(*zip(o, tip, strict=True), color=AXES_RGB[k], lw=width)


def _draw_scene(ax, system: SystemDescription, s: Scene, size: float, labels: bool) -> None:
    for k, (chain, base, hand, m) in enumerate(
        zip(s.chains, s.bases, s.hands, system.arms, strict=True)
    ):
        ax.plot(*chain.T, color="0.35", lw=3, marker="o", ms=3)
        _frame(ax, base, size)
        _frame(ax, hand, 0.6 * size)
        if labels:
            ax.text(*base[:3, 3], f"  arm {k} ({m.arm.name})", fontsize=8)
        o_h = hand[:3, 3]  # the virtual stick l_hi from O_a to O_hi
        ax.plot(*zip(s.object_pose[:3, 3], o_h, strict=True), "--", color="0.5", lw=1)
    hull = np.array([h[:3, 3] for h in s.hands] + [s.hands[0][:3, 3]])
    ax.plot(*hull.T, color="tab:orange", lw=2, alpha=0.7)
    _frame(ax, s.object_pose, size, 2.5)
    _frame(ax, s.contact_pose, 0.5 * size)
    if labels:
        ax.text(*s.object_pose[:3, 3], "  Σa", fontsize=9)
        ax.text(*s.contact_pose[:3, 3], "  Σe", fontsize=8)
    ax.scatter(*s.object_pose[:3, 3], s=90, color=OBJECT_COLOUR, depthshade=False, zorder=10)


def _limits(ax, pts: np.ndarray, elev: float, azim: float) -> float:
    """Per-axis ranges at one scale (a flat cell stays flat, and fills the picture); the span."""
    span = float(np.ptp(pts, axis=0).max()) or 1.0
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = 0.5 * (lo + hi), np.maximum(0.5 * (hi - lo), 0.2 * span) + 0.1 * span
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
    ax.set_box_aspect(tuple(half / half.max()), zoom=1.1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=elev, azim=azim)
    return span


def _figure():
    require("view", "drawing a system (generator.view)")  # every picture starts here
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 6), dpi=100)
    return fig, fig.add_subplot(projection="3d")


def draw(system: SystemDescription, elev: float = 25.0, azim: float = -60.0):
    """(figure, axes, scene): the picture (module docstring), the view from ``elev``/``azim``
    (degrees, matplotlib's)."""
    s = scene(system)
    fig, ax = _figure()
    span = _limits(ax, s.points, elev, azim)
    _draw_scene(ax, system, s, 0.08 * span, labels=True)
    ax.set_title(f"{system.name} at home: r = {system.r}, n = {system.n}", fontsize=10)
    return fig, ax, s


FPS = 15
"""Frames per second of ``animate``'s GIF (the run is sampled at this rate of its own time)."""


def animate(
    system: SystemDescription,
    t: np.ndarray,
    theta: np.ndarray,
    out: str | Path,
    title: str = "",
    elev: float = 25.0,
    azim: float = -60.0,
) -> Path:
    """A GIF of a run: the cell at the simulated joint angles ``theta`` (K, n) at times ``t``
    (K,), FPS frames per simulated second, the object's path so far in magenta; written
    atomically."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    t, theta = np.asarray(t, dtype=float), np.asarray(theta, dtype=float)
    picks = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, 1.0 / FPS))
    picks = np.minimum(picks, len(t) - 1)
    scenes = [scene(system, theta[k]) for k in picks]
    path = np.array([sc.object_pose[:3, 3] for sc in scenes])
    fig, ax = _figure()
    everything = np.vstack([sc.points for sc in scenes])
    span = float(np.ptp(everything, axis=0).max()) or 1.0

    def frame(i: int):
        ax.cla()
        _limits(ax, everything, elev, azim)
        _draw_scene(ax, system, scenes[i], 0.08 * span, labels=False)
        ax.plot(*path[: i + 1].T, color=OBJECT_COLOUR, lw=1)
        ax.set_title(f"{title or system.name}   t = {t[picks[i]]:.2f} s", fontsize=10)

    anim = FuncAnimation(fig, frame, frames=len(scenes))
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp.gif")
    try:
        anim.save(tmp, writer=PillowWriter(fps=FPS))
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
        import matplotlib.pyplot as plt

        plt.close(fig)
    return out


def pixel(fig, ax, point) -> tuple[float, float]:
    """Where a Σ0 point lands in the saved picture: (column, row) in pixels from its top left."""
    from mpl_toolkits.mplot3d import proj3d

    fig.canvas.draw()
    x, y, _ = proj3d.proj_transform(*point, ax.get_proj())
    col, row_up = ax.transData.transform((x, y))
    return float(col), float(fig.bbox.height - row_up)


def save(system: SystemDescription, out: str | Path, force: bool = False, **view) -> Path:
    """Draw ``system`` and write the PNG to ``out`` (module docstring); ``NotOurs`` for a file
    multiarm did not write."""
    out = Path(out)
    check_ours(out, lambda head: SOFTWARE.encode() in head, "multiarm view", force)
    fig, _, _ = draw(system, **view)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", metadata={"Software": SOFTWARE})
    import matplotlib.pyplot as plt

    plt.close(fig)
    replace_atomically(out, buffer.getvalue())
    return out
