"""Writing a file a user may own: atomically, and never over one the tool did not write.

``replace_atomically`` writes through a temporary file in the target's folder, flushed to disk,
then ``os.replace``: a reader (or a crash, a full disk, a kill) sees the old file or the new
one, never part of one, and a failed write leaves the old file as it was. ``check_ours`` is the
rule for overwriting: a file is replaced only when it carries the tool's own mark (e.g. the
``# multiarm close:`` header) or the user says ``--force``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO


class NotOurs(ValueError):
    """An existing file that the tool did not write, which it will not replace."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def _temporary(path: Path, mode: str, **open_args) -> Iterator[tuple[IO, str]]:
    """(handle, name) of a temporary file beside ``path``, flushed to disk and given the mode a
    plain ``open`` would (0666 less the umask, not mkstemp's 0600) when the block ends; on any
    failure it is removed, and an OSError names ``path`` (write() errors such as ENOSPC carry
    no file name)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **open_args) as fh:
            yield fh, tmp
            fh.flush()
            os.fsync(fh.fileno())
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_writer(path: str | Path, mode: str = "wb", **open_args) -> Iterator[IO]:
    """A file handle whose contents replace ``path`` when the block ends without an exception
    (module docstring; the file's mode as ``_temporary`` gives it). OSError on failure, naming
    ``path``, with ``path`` untouched."""
    path = Path(path)
    with _temporary(path, mode, **open_args) as (fh, tmp):
        yield fh
    try:
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is None:
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def staged(path: str | Path, data: bytes) -> Path:
    """``data`` written and flushed to a temporary file beside ``path`` (``_temporary``), for
    the caller to ``os.replace`` over ``path`` later: several files staged first and renamed
    together leave the old set whole if space runs out while writing. OSError naming ``path``
    on failure, nothing left behind."""
    with _temporary(Path(path), "wb") as (fh, tmp):
        fh.write(data)
    return Path(tmp)


def replace_atomically(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (``atomic_writer``); OSError on failure, ``path`` untouched."""
    with atomic_writer(path) as fh:
        fh.write(data)


def check_ours(path: str | Path, is_ours: Callable[[bytes], bool], what: str, force: bool) -> None:
    """Raise ``NotOurs`` when ``path`` exists, ``is_ours(its first 4 kB)`` is false and not
    ``force``; ``what`` names the writer in the message."""
    path = Path(path)
    if force or not path.exists():
        return
    head = b""
    if path.is_file():
        try:
            with path.open("rb") as fh:
                head = fh.read(4096)
        except OSError:
            pass  # unreadable: not known to be ours
    if not head or not is_ours(head):
        raise NotOurs(
            f"{path} exists and was not written by {what}; choose another output, or pass "
            "--force to replace it"
        )
