"""Shared vocabulary of the benchmark runner and its report: the fixed workloads and the
accessors of a results dictionary (``run.run_benchmarks``, ``benchmarks/results.json``)."""

from __future__ import annotations

import re
from collections.abc import Iterator

BUNDLE_SYSTEM = "dual_puma560_rod"
"""The system whose per-arm bundle and control step are timed at r = 2."""
ARMSTRONG_OPS = 1165
"""D + E of the PUMA 560 in the explicit model of Armstrong, Khatib & Burdick (1986)."""


def median_ns(res: dict, name: str) -> float | None:
    v = res["timing"]["variants"].get(name)
    return v["median_ns"] if v else None


def best_variant(
    res: dict, group: str, suffix: str, prefix: str = "pin"
) -> tuple[str, float] | None:
    """The fastest variant (name, median ns) of ``group`` whose name starts with ``prefix`` and
    ends with ``suffix``, or None."""
    t = res["timing"]["variants"]
    c = {
        k: v["median_ns"]
        for k, v in t.items()
        if v["group"] == group and k.startswith(prefix) and k.endswith(suffix)
    }
    if not c:
        return None
    k = min(c, key=c.get)
    return k, c[k]


def arm_count_of(variant: str) -> int:
    m = re.search(r"ring(\d+)_", variant)
    return int(m.group(1)) if m else 2


def callgrind_ir(res: dict, name: str) -> float | None:
    """Instructions per call of variant ``name`` from the callgrind runs, or None."""
    c = res.get("callgrind", {}).get(name)
    return c.get("Ir") if c else None


def ratio(a, b, digits: int = 2) -> str:
    """a / b for a table cell; "-" when either is missing or b is zero."""
    return "-" if a is None or b is None or not b else f"{a / b:.{digits}f}"


def table(header: str) -> Iterator[str]:
    """A markdown table's header row and its separator (indented as the header is)."""
    yield header
    yield (
        header[: len(header) - len(header.lstrip())]
        + "|"
        + "---|" * (header.strip().count("|") - 1)
    )
