"""Ctrl-C that is never lost: a SIGINT sets a flag as well as raising KeyboardInterrupt.

Python delivers SIGINT as a KeyboardInterrupt wherever the interpreter happens to be; inside
CasADi's SWIG operator wrappers (``casadi.py``'s ``__add__``/``__mul__`` while a symbolic model is
built) that exception is swallowed and the run carries on to write its files. ``install`` (the
command line does it) makes the handler also set a flag that long steps test at their stage
boundaries (``raise_if_interrupted``) and the command tests when it returns, so an interrupt
stops the run at the next stage at the latest and the command exits 130.
"""

from __future__ import annotations

import signal
import threading

_interrupted = threading.Event()


def _on_sigint(signum, frame) -> None:
    _interrupted.set()
    raise KeyboardInterrupt


_previous: list = []


def install() -> None:
    """Route SIGINT through the flag (main thread only; elsewhere signals cannot be set)."""
    _interrupted.clear()
    if threading.current_thread() is threading.main_thread():
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            _previous.append(signal.signal(signal.SIGINT, _on_sigint))


def uninstall() -> None:
    """Undo ``install``: the handler before it back, the flag cleared (so that a library caller
    of the command, e.g. a test, is not interrupted later by a Ctrl-C the command handled)."""
    if _previous and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _previous.pop())
    _interrupted.clear()


def interrupted() -> bool:
    """Whether a SIGINT arrived since ``install``."""
    return _interrupted.is_set()


def raise_if_interrupted() -> None:
    """KeyboardInterrupt if a SIGINT arrived (and was perhaps swallowed) since ``install``."""
    if _interrupted.is_set():
        raise KeyboardInterrupt
