"""Writing a closed system file back (``multiarm close``), with tomli-w.

The written file is the user's file with only the solved ``home`` or ``base`` of each arm
replaced: every other key keeps its value and, within each table, its order (tomli-w writes a
table's plain values before its sub-tables and one array element per line; TOML gives order no
meaning). Comments cannot survive a TOML parser, so the file's leading comment block is copied
after a header that says what was solved, by which command and version, and the residuals.
"""

from __future__ import annotations

import copy
import os
import re
import textwrap
import tomllib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import tomli_w

from ..files import replace_atomically
from . import spatial
from .arm import preset_names as arm_presets
from .closure import ArmClosure, conditioning, nearest_limit
from .fields import Reader
from .system import (
    ArmMount,
    PartialSystem,
    SystemDescription,
    closure_residuals,
    parse_system,
)

HEADER = "# multiarm close: "
"""Prefix of every header line (a closed file closed again loses its old header)."""
ANGLE_DECIMALS = 10
"""Decimals of written angles (degrees): 1e-10 deg is 2e-12 rad, 1e-6 of the closure
tolerance, and fixed rounding makes the file independent of the last bits of the solver."""
LENGTH_DECIMALS = 12
"""Decimals of written lengths (m): 1e-12 m, as fine as the angles at 1 m."""


def _number(x: float, decimals: int) -> float:
    return float(round(float(x), decimals)) + 0.0  # + 0.0 turns -0.0 into 0.0


def home_values(closure: ArmClosure, partial: PartialSystem, k: int) -> list[float]:
    """A home as a system file writes it: degrees for revolute joints, m for prismatic."""
    joints = partial.system.arms[k].arm.joints
    return [
        _number(np.degrees(v), ANGLE_DECIMALS)
        if j.kind == "revolute"
        else _number(v, LENGTH_DECIMALS)
        for v, j in zip(closure.home, joints, strict=True)
    ]


def pose_table(pose: np.ndarray) -> dict:
    """{xyz (m), rpy (deg)} of a (4, 4) pose, as system files write poses."""
    rpy = np.degrees(spatial.matrix_rpy(pose[:3, :3]))
    return {
        "xyz": [_number(v, LENGTH_DECIMALS) for v in pose[:3, 3]],
        "rpy": [_number(v, ANGLE_DECIMALS) for v in rpy],
    }


def closed_data(
    partial: PartialSystem, closures: Sequence[ArmClosure], out_dir: Path
) -> tuple[dict, list[str]]:
    """The file's tables with the solved homes and bases, and the arm-file paths that had to be
    rewritten to stay valid from ``out_dir`` (relative paths are relative to the system file)."""
    data = copy.deepcopy(partial.data)
    moved = []
    elsewhere = (
        partial.base_dir is not None and Path(out_dir).resolve() != partial.base_dir.resolve()
    )
    for k, (row, c) in enumerate(zip(data["arms"], closures, strict=True)):
        if c.solved == "home":
            row["home"] = home_values(c, partial, k)
        elif c.solved == "base":
            row["base"] = pose_table(c.base)
        spec = row["arm"]
        if elsewhere and spec not in arm_presets() and not Path(spec).is_absolute():
            new = Path(os.path.relpath(partial.base_dir / spec, out_dir)).as_posix()
            if new != spec:
                row["arm"] = new
                moved.append(f"arms[{k}].arm")
    return data, moved


def leading_comments(text: str) -> list[str]:
    """The comment lines at the top of a TOML text, without an earlier close header."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        if not line.startswith(HEADER):
            lines.append(line)
    return lines


_MULTILINE_ARRAY = re.compile(r"= \[\n((?:    [^\[\]\n]+,\n)+)\]")


def one_line_arrays(text: str) -> str:
    """tomli_w's TOML with every array of scalars on one line (``home = [0, 30, -180]``, as a
    person writes them), not one element per line."""

    def join(m: re.Match) -> str:
        items = [line.strip().removesuffix(",") for line in m.group(1).splitlines()]
        return "= [" + ", ".join(items) + "]"

    return _MULTILINE_ARRAY.sub(join, text)


def write_closed_system(
    partial: PartialSystem,
    closures: Sequence[ArmClosure],
    out: Path,
    provenance: str,
    method: Sequence[str],
) -> tuple[SystemDescription, list[str]]:
    """Write the closed system to ``out`` after loading it as ``load_system`` would (a
    DescriptionError leaves no file). ``provenance`` names the command and version, ``method``
    (lines) what was solved and how. Returns the loaded system and the header lines
    (unprefixed)."""
    out = Path(out)
    data, moved = closed_data(partial, closures, out.parent)
    body = one_line_arrays(tomli_w.dumps(data))
    # The folder first: arm paths through it (../arms/x.toml) resolve only once it exists.
    out.parent.mkdir(parents=True, exist_ok=True)
    closed = parse_system(tomllib.loads(body), Reader(str(out)), out.parent)
    lines = [provenance, *method]
    if moved:
        lines.append(f"{', '.join(moved)} rewritten relative to this file's folder")
    for k, (c, mount, residual) in enumerate(
        zip(closures, closed.arms, closure_residuals(closed), strict=True)
    ):
        lines.append(_arm_line(k, c, mount, residual))
    # Each line wrapped to 100 columns, continuation lines indented.
    width = 100 - len(HEADER)
    header = [
        HEADER + part
        for line in lines
        for part in textwrap.wrap(line, width, subsequent_indent="  ", break_on_hyphens=False)
    ]
    comments = leading_comments(partial.text)
    text = "\n".join(header + (["#"] + comments if comments else [])) + "\n" + body
    replace_atomically(out, text.encode("utf-8"))  # the old file stays whole if this fails
    return closed, lines


def _arm_line(k: int, c: ArmClosure, mount: ArmMount, residual: tuple[float, float]) -> str:
    """What was done to arm k, its residual, conditioning and clearance from its limits."""
    what = {"home": "home solved", "base": "base moved", "": "home and base kept"}[c.solved]
    return (
        f"arm {k} ({mount.arm.name}): {what}{f' ({c.note})' if c.note else ''}; residual "
        f"{residual[0] * 1e3:.2g} mm, {np.degrees(residual[1]):.2g} deg; sigma_min/sigma_max "
        f"{conditioning(mount.arm, mount.home):.3f}; {nearest_limit(mount.arm, mount.home)}"
    )
