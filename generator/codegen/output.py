"""Where ``multiarm generate`` writes: an output folder is new, empty, or one it wrote before
(its manifest.json names multiarm as the generator); anything else is a user's folder, which is
never overwritten without ``force``. Every problem is an ``OutputError`` with one line naming the
path, never an OSError traceback.

How it writes (``write_output``): every new file is first written in full to a temporary file
beside its name (``files.staged``); a full disk or a kill while writing leaves the old folder
as it was, manifest and all (the temporary files removed). Only then does the folder change:
manifest.json is replaced by ``PARTIAL`` (a marker that names multiarm, so a rerun may write
there again, but no reader trusts the folder: they all read the manifest), each staged file is
renamed over its name (``os.replace``: a reader sees the old file or the new one, never half of
one), and the new manifest, with the SHA-256 of the files it vouches for, is the last file
renamed into place. Renames take no space, so only a kill inside that last step (a few
renames) leaves a folder without a manifest, refused by every reader, its files still whole.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

from ..files import staged

PARTIAL = ".multiarm-partial"
"""The marker of a folder multiarm is writing (or was, when a generation was interrupted)."""


def sha256_text(text: str) -> str:
    """The SHA-256 (hex) of ``text`` as written, UTF-8."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class OutputError(ValueError):
    """The output folder cannot or must not be written."""


def _ours(folder: Path) -> dict | None:
    """The manifest of a folder multiarm generated (or the marker of one it was writing), or
    None."""
    for name in ("manifest.json", PARTIAL):
        try:
            manifest = json.loads((folder / name).read_text(encoding="utf-8"))
            break
        except (OSError, ValueError):
            continue
    else:
        return None
    return (
        manifest if isinstance(manifest, dict) and manifest.get("generator") == "multiarm" else None
    )


def prepare_output(out_dir: str | Path, force: bool = False) -> Path:
    """Check ``out_dir`` and create it; returns it as a Path."""
    if str(out_dir).strip() == "":
        raise OutputError("the output folder is empty; give one, e.g. -o generated/<system>")
    out = Path(out_dir)
    try:
        return _prepare(out, force)
    except OSError as exc:  # e.g. a name too long, a folder without permission
        raise OutputError(f"cannot use {out}: {exc.strerror or exc}") from None


def _prepare(out: Path, force: bool) -> Path:
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} is a file, not a folder")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"{out}: {parent} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and _ours(out) is None and not force:
        raise OutputError(
            f"{out} is not empty and was not written by multiarm generate (no manifest.json of "
            "ours); choose a new or empty folder, or pass --force to write into it anyway"
        )
    out.mkdir(parents=True, exist_ok=True)
    return out


def _keep_edited_templates(out: Path, old: dict | None, files: dict[str, str]) -> dict:
    """``files`` with every template the user edited (``example/main.c``: its content is not
    what the last generation recorded under ``templates``, or there is no record) written
    beside it as ``<name>.new`` instead of over it."""
    recorded = (old or {}).get("templates") or {}
    kept = dict(files)
    for name in TEMPLATES:
        path = out / name
        if name not in files or not path.is_file():
            continue
        current = hashlib.sha256(path.read_bytes()).hexdigest()
        if current in (recorded.get(name), sha256_text(files[name])):
            continue  # as generated (or already the new one): replace it
        kept[f"{name}.new"] = kept.pop(name)
        print(
            f"multiarm generate: kept your edited {path}; the new one is {path}.new",
            file=sys.stderr,
        )
    return kept


TEMPLATES = ("example/main.c",)
"""Files a user is expected to adapt: never replaced once edited (``_keep_edited_templates``)."""


def write_output(out: Path, files: dict[str, str]) -> None:
    """Write ``files`` (name -> text) into ``out`` (module docstring: manifest.json last) and
    delete the files an earlier generation there listed in its manifest that this one no longer
    writes (e.g. a renamed prefix's .h)."""
    old = _ours(out)
    stale = set()
    if old is not None and isinstance(old.get("files"), dict):
        listed = old["files"]
        names = [listed.get("header"), listed.get("cmake"), *(listed.get("sources") or [])]
        stale = {n for n in names if isinstance(n, str) and "/" not in n} - set(files)
    files = _keep_edited_templates(out, old, files)
    order = [n for n in files if n != "manifest.json"]
    order += ["manifest.json"] if "manifest.json" in files else []
    marker = json.dumps({"generator": "multiarm", "writing": order}).encode()
    if old is not None:  # what a killed generation here left staged
        for name in [PARTIAL, *order]:
            for tmp in (out / name).parent.glob(f".{Path(name).name}.*.tmp"):
                tmp.unlink(missing_ok=True)
    temps: dict[str, Path] = {}
    try:
        for name in [PARTIAL, *order]:  # everything written before anything changes
            data = marker if name == PARTIAL else files[name].encode("utf-8")
            temps[name] = staged(out / name, data)
    except OSError as exc:
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)
        raise OutputError(
            f"cannot write {exc.filename or out}: {exc.strerror or exc} (the folder is as it was)"
        ) from None
    try:
        for name in [PARTIAL, *order]:
            os.replace(temps[name], out / name)
            del temps[name]
            if name == PARTIAL:
                (out / "manifest.json").unlink(missing_ok=True)
        for name in stale:
            (out / name).unlink(missing_ok=True)
        (out / PARTIAL).unlink(missing_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write into {out}: {exc.strerror or exc}") from None
    finally:
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)
