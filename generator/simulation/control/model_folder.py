"""The generated C folder a simulation compiles its controller with, checked against the system.

The controller of ``multiarm simulate`` is the C runtime compiled with a folder written by
``multiarm generate``. That folder must be the model of the system the plant simulates: a folder
of another system (or of edited description files) runs, but controls the wrong robot.

``folder_for(system, generated)``
    - ``generated`` given: ``codegen.provenance.check_folder`` (the system's dimensions and
      description digest); a mismatch raises ``GeneratedFolderError`` with a one-line message.
    - otherwise the committed ``generated/<name>`` when it passes that check (the paper's
      dual_puma560_rod), else the system's C generated with the default ``SystemModelOptions``
      into the build cache (``resources.build_cache()/generated/<name>-<digest>``), keyed
      by the description digest and reused by later runs. Generating prints one line on stderr.
A system built in memory (no files, no digest) is checked by its dimensions only, and
generated afresh into the cache on every call.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from ...codegen.api import API_VERSION
from ...codegen.binding import read_manifest
from ...codegen.emit import generate_system, model_options_record
from ...codegen.provenance import GeneratedFolderError, check_folder, system_digest
from ...codegen.runtime_binding import DEFAULT_GENERATED
from ...description.system import SystemDescription
from ...model.symbolic_system import SystemModelOptions
from ...resources import build_cache

COMMITTED = DEFAULT_GENERATED.parent
"""The repository's generated/ folder (committed models, by system name)."""


def _note(msg: str) -> None:
    print(f"multiarm simulate: {msg}", file=sys.stderr, flush=True)


def cached_folder(system: SystemDescription, progress: Callable[[str], None] = _note) -> Path:
    """The system's C (default model options) in the build cache, generated on first use."""
    options = SystemModelOptions()
    digest = system_digest(system, model_options_record(options))
    root = build_cache() / "generated"
    root.mkdir(parents=True, exist_ok=True)
    prefix = system.name  # a valid prefix: the loader checks names (description.names)
    if digest is None:  # nothing to key it by: a fresh folder each time
        target = Path(tempfile.mkdtemp(prefix=f"{prefix}-", dir=root))
        progress(f"generating the C model of {system.name} into {target}")
        generate_system(system, target, prefix, options=options)
        return target
    # the C API version too: a folder of an older multiarm in the cache is not this one's
    target = root / f"{prefix}-{digest[:16]}-api{API_VERSION}"
    if (target / "manifest.json").is_file():
        try:
            read_manifest(target)  # its files are the ones its manifest vouches for
            return target
        except (ValueError, RuntimeError):  # edited, truncated or an older multiarm's
            shutil.rmtree(target, ignore_errors=True)
    progress(
        f"generating the C model of {system.name} into {target} (once per description; "
        "compiling it takes a minute or two)"
    )
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=root))
    try:
        generate_system(system, tmp, prefix, options=options)
        try:
            os.replace(tmp, target)
        except OSError:  # another run wrote the same folder meanwhile: keep theirs
            if not (target / "manifest.json").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target


def folder_for(
    system: SystemDescription,
    generated: str | Path | None = None,
    progress: Callable[[str], None] = _note,
) -> Path:
    """The generated folder to compile the controller of ``system`` with (module docstring)."""
    if generated is not None:
        check_folder(system, generated)
        return Path(generated)
    committed = COMMITTED / system.name
    if (committed / "manifest.json").is_file():
        try:
            check_folder(system, committed)
            return committed
        except GeneratedFolderError:
            pass  # stale or another system's: generate the system's own
    return cached_folder(system, progress)


__all__ = [
    "COMMITTED",
    "GeneratedFolderError",
    "cached_folder",
    "check_folder",
    "folder_for",
    "system_digest",
]
