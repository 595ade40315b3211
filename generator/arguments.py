"""argparse types for the command line's numbers and folders: a bad value is argparse's one-line
usage error (exit 2), never a traceback or a run that checks nothing (``--samples 0``)."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    v = _integer(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (random seeds, counts that may be zero)."""
    v = _integer(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, stiffnesses)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def unit_fraction(text: str) -> float:
    """A number in (0, 1] (a ratio such as sigma_min / sigma_max)."""
    v = positive_float(text)
    if v > 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {text}")
    return v


def generated_folder(text: str) -> str:
    """A folder written by ``multiarm generate`` (it has a manifest.json)."""
    p = Path(text)
    if not text.strip() or not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is not a folder")
    if not (p / "manifest.json").is_file():
        raise argparse.ArgumentTypeError(
            f"{text!r} has no manifest.json: not a folder written by multiarm generate"
        )
    return text


def output_folder(text: str) -> str:
    """A folder to write into, existing or not: not empty, not a file, not below a file, and
    below a folder this process may write; checked before a run, not after it."""
    if not text.strip():
        raise argparse.ArgumentTypeError("the folder name is empty")
    p = Path(text)
    try:
        existing = next(q for q in (p, *p.parents) if q.exists())  # "." or "/" at the latest
    except OSError as exc:  # e.g. a name longer than the file system allows
        raise argparse.ArgumentTypeError(f"cannot use {text[:80]!r}: {exc.strerror}") from None
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {str(existing)!r} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: {str(existing)!r} is not writable")
    return text


def output_file(text: str) -> str:
    """A file to write: not an existing folder, in a folder ``output_folder`` accepts."""
    if Path(text).is_dir() or text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, not a file")
    output_folder(str(Path(text).parent))
    return text
