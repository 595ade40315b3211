"""The one measure of how far a computed quantity is from a reference value.

Every comparison in the package (the symbolic model against Pinocchio, the compiled C against
the CasADi model, the SymPy model against CasADi) reports ``relative_error``; what differs
between them is only the magnitude below which an error counts as absolute (``floor``), and each
caller states why it chose its floor.

The worst of many such errors is folded with ``worse`` (or kept with its case by
``WorstError``), never with Python's ``max``: ``max(0.0, nan)`` is 0.0, so a model that returns
NaN at some states would report the error of the others. Here a non-finite error is the worst
there is: NaN (nothing could be compared) above +inf above any number.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np


def relative_error(value, reference, floor: float = 1.0) -> float:
    """max |value − reference| / max(floor, max |reference|).

    ``floor = 1`` (the default) makes the error relative for quantities of magnitude above one
    (in SI units) and absolute below, where independent algorithms' round-off is absolute.
    ``floor = 0`` makes it purely relative (an exact zero reference then gives the absolute
    error), which suits two evaluations of one expression graph. Empty arrays give 0."""
    value = np.asarray(value, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if reference.size == 0:
        return 0.0
    err = float(np.abs(value - reference).max())
    scale = max(floor, float(np.abs(reference).max()))
    return err / scale if scale > 0 else err


def worse(a: float, b: float) -> float:
    """The worse of two errors: NaN if either is NaN, else the larger (+inf above any number)."""
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.nan
    return a if a >= b else b


def worst(errors: Iterable[float]) -> float:
    """The worst of ``errors`` (``worse`` folded; 0 for none)."""
    out = 0.0
    for e in errors:
        out = worse(out, e)
    return out


def _severity(e: float) -> tuple[int, float]:
    return (1, 0.0) if math.isnan(e) else (0, e)


@dataclass
class WorstError:
    """A running worst error (``worse``) and the case it first reached that value at."""

    value: float = 0.0
    """The worst error so far (NaN once any error was NaN)."""
    where: Any = None
    """What ``add`` was given with the error that made ``value`` what it is (e.g. the state)."""

    def add(self, error: float, where: Any = None) -> None:
        e = float(error)
        if _severity(e) > _severity(self.value):
            self.value, self.where = e, where

    def within(self, tolerance: float) -> bool:
        """Whether the worst error is a finite number at most ``tolerance``."""
        return math.isfinite(self.value) and self.value <= tolerance

    def __float__(self) -> float:
        return self.value
