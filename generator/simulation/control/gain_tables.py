"""The synthesised gains, stored: a user cache, one file per cell.

One concept: where ``synthesis.synthesise``'s results live and how a run finds them. A result
is keyed by everything the synthesis reads (``key``): the cell's numbers (each hand's tip
inertia and Jacobian at O_a, the joints' mass matrices and friction, the object, the contact
lever), the plant profile it was designed on (its seeds left out), the period,
the experiment, the digest of the experiment's reference path (the score's tracking term) and
``VERSION`` (bumped whenever the search or its loop model changes). So a
stored table is used only for the very cell it was made for: an edited preset, a user's own
system or another profile is synthesised afresh (2-5 minutes) and cached.

    cache      <user cache>/gains/<key>.json, written atomically on first use; an unreadable
               file is synthesised again and replaced.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...files import replace_atomically
from ...resources import user_cache
from .gains import Gains
from .synthesis import FIELDS

VERSION = 13
"""The synthesis' version in every key: results of another version are not reused."""


def _note(msg: str) -> None:
    print(f"multiarm: {msg}", file=sys.stderr, flush=True)


def _profile_record(profile) -> dict:
    from ..plant.profile import jsonable

    rec = jsonable(dataclasses.asdict(profile))
    for part in ("mismatch", "sensors"):
        if isinstance(rec.get(part), dict):
            rec[part].pop("seed", None)
    rec.pop("name", None)
    return rec


def key(system, experiment: str, profile, period: float, path=None) -> str:
    """The sha256 of what the synthesis reads (module docstring)."""
    from .loop_model import cell_directions

    cd = cell_directions(system)
    h = hashlib.sha256()
    arrays = [
        *cd.cell.tip,
        *cd.cell.tip_jacobian,
        *cd.cell.mass_matrix,
        *cd.viscous,
        *cd.coulomb,
        np.asarray(cd.cell.object_inertia, dtype=float),
        np.asarray([cd.cell.object_mass], dtype=float),
        np.asarray(system.contact.point, dtype=float),
    ]
    for a in arrays:
        h.update(np.round(np.asarray(a, dtype=float), 12).tobytes())
    meta = {
        "version": VERSION,
        "experiment": experiment,
        "period": round(float(period), 9),
        "profile": _profile_record(profile),
        "arms": [m.arm.n for m in system.arms],
        "redundant": [m.arm.n > 6 for m in system.arms],
        "path": None if path is None else path.digest(),
    }
    h.update(json.dumps(meta, sort_keys=True, default=str).encode())
    return h.hexdigest()


def entry(result, key_: str, experiment: str) -> dict:
    """The stored form of a ``synthesis.Synthesis``."""
    rec = result.record()
    rec.pop("channels", None)
    return {"key": key_, "experiment": experiment, "version": VERSION, **rec}


def gains_of(entry_: dict, base: Gains) -> Gains:
    """``base`` (the law's structure) with the stored entry's gains."""
    g = entry_["gains"]
    values = {k: tuple(g[k]) if isinstance(g[k], list) else g[k] for k in FIELDS}
    note = (base.note + " [synthesised: cell_model, GM 6 dB / PM 45 deg per channel]").strip()
    return dataclasses.replace(base, **values, note=note)


def _cache_path(key_: str) -> Path:
    return user_cache() / "gains" / f"{key_}.json"


def find(system, experiment: str, profile, period: float, path=None) -> dict | None:
    """The cached entry for this cell (and reference ``path``), None if none."""
    k = key(system, experiment, profile, period, path)
    file = _cache_path(k)
    if file.is_file():
        try:
            e = json.loads(file.read_text())
        except (OSError, ValueError):
            return None  # unreadable: synthesised again and replaced
        if e.get("key") == k:
            return e
    return None


def synthesised(
    system,
    experiment: str,
    profile,
    period: float,
    base: Gains,
    progress: Callable[[str], None] = _note,
    path=None,
) -> dict:
    """The entry for this cell: cached, or synthesised now from ``base`` (the law's structure:
    ``gain_rule.derive(..., checked=False)``'s gains) and cached (atomically); ``path`` the
    experiment's reference path (``synthesis.synthesise``)."""
    found = find(system, experiment, profile, period, path)
    if found is not None:
        return found
    from .synthesis import synthesise

    progress(
        f"synthesising the gains of {system.name} for {experiment} at {period * 1e3:g} ms "
        "(once per cell and cached; 2-5 minutes on one core)"
    )
    k = key(system, experiment, profile, period, path)
    e = entry(synthesise(system, experiment, profile, period, start=base, path=path), k, experiment)
    text = json.dumps(e, indent=1)
    e = json.loads(text)  # the stored form: a fresh entry and a cached one are alike
    try:
        replace_atomically(_cache_path(k), text.encode())
    except OSError as exc:  # a read-only cache: the result is used, not kept
        progress(f"could not cache the gains ({exc}); they are used for this run only")
    return e


__all__ = ["FIELDS", "VERSION", "entry", "find", "gains_of", "key", "synthesised"]
