"""Where multiarm's non-Python files are, and where it caches what it builds.

The one module that locates them; every other asks it. Installed from a wheel, the C runtime's
sources and the committed generated folder are package data under ``generator/_data/``
(pyproject.toml maps them from the repository's top-level ``runtime_c/`` and ``generated/``); in a
checkout (an editable install, or running from the source tree) they are those folders. What only
a checkout has (``benchmarks/``, ``BENCHMARKS.md``) is found through ``checkout()``.

Caches never go into the package or the current folder: compiled libraries go to
``$MULTIARM_BUILD_CACHE`` or else ``<user cache>/build``, the SymPy models to
``<user cache>/sympy``, the user cache being ``platformdirs.user_cache_dir("multiarm")``
(``$XDG_CACHE_HOME/multiarm`` or ``~/.cache/multiarm`` on Linux).
"""

from __future__ import annotations

import os
from pathlib import Path

import platformdirs

PACKAGE = Path(__file__).resolve().parent
DATA = PACKAGE / "_data"
"""The package data of a wheel (absent in a checkout)."""

DEFAULT_SYSTEM = "dual_puma560_rod"
"""The system whose generated folder ships (the runtime's and the simulations' default)."""


def checkout() -> Path | None:
    """The repository this package runs from, or None when it is installed."""
    root = PACKAGE.parent
    if (root / "pyproject.toml").is_file() and (root / "runtime_c").is_dir():
        return root
    return None


def _data(name: str) -> Path:
    """``_data/<name>`` of a wheel, else ``<checkout>/<name>``. Never raises: when neither
    exists (a broken install) the wheel's path is returned and opening it names it."""
    packaged = DATA / name
    root = checkout()
    if not packaged.exists() and root is not None:
        return root / name
    return packaged


def runtime_dir() -> Path:
    """The C runtime's folder: its API ``include/multiarm_runtime.h`` and its sources ``src/``
    (the ``.c`` files and their private header)."""
    return _data("runtime_c")


def runtime_sources(root: Path | None = None) -> list[Path]:
    """The C runtime's translation units, ``src/*.c`` of ``root`` (default ``runtime_dir()``),
    sorted: every build of the runtime compiles all of them, with ``include/`` on the include
    path. The one list of them in Python; CMake and the shell scripts glob the same folder."""
    return sorted((Path(root) if root is not None else runtime_dir()).joinpath("src").glob("*.c"))


def runtime_files(root: Path | None = None) -> list[str]:
    """Every file a build of the runtime reads, relative to ``root`` (default ``runtime_dir()``):
    ``include/*.h``, then ``src/``'s private headers and ``runtime_sources``."""
    root = Path(root) if root is not None else runtime_dir()
    files = sorted(root.joinpath("include").glob("*.h")) + sorted(root.joinpath("src").glob("*.h"))
    return [p.relative_to(root).as_posix() for p in files + runtime_sources(root)]


def generated_dir(system: str = DEFAULT_SYSTEM) -> Path:
    """The committed generated C of ``system`` (only the dual PUMA 560 ships)."""
    return _data("generated") / system


def user_cache() -> Path:
    """``platformdirs.user_cache_dir("multiarm")``, which honours XDG_CACHE_HOME."""
    return Path(platformdirs.user_cache_dir("multiarm"))


def build_cache() -> Path:
    """Compiled libraries and the benchmark build: $MULTIARM_BUILD_CACHE, else
    ``<user cache>/build``."""
    env = os.environ.get("MULTIARM_BUILD_CACHE")
    return Path(env) if env else user_cache() / "build"


def sympy_cache() -> Path:
    """The pickled SymPy models (``generator.model.sympy_arm``): ``<user cache>/sympy``."""
    return user_cache() / "sympy"
