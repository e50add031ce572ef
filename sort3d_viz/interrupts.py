"""Ctrl-C and SIGTERM as an interrupt that never lands inside numba's compiler or inside a finaliser.

Python raises the KeyboardInterrupt wherever the main thread happens to be. On a fresh install the first
frames compile the tracker's kernels for seconds, and an interrupt raised inside numba breaks the compile:
a ``RuntimeError`` and its traceback, exit 1, the recording left ``.partial``. One raised inside a
finaliser (llvmlite's, while it collects its objects) is printed as "Exception ignored" and dropped, so
the run went on. Here such an interrupt is held, unprinted, and raised at the next frame (:func:`check`).
"""

from __future__ import annotations

import signal
import sys
from typing import Any

_held = False  #: an interrupt came while it could not be raised
_default_unraisable = sys.unraisablehook


def interrupt() -> None:
    """Raise KeyboardInterrupt now, or, while numba compiles on this thread, at the next :func:`check`."""
    global _held
    if _compiling():
        _held = True
        return
    raise KeyboardInterrupt


def on_signal(signum: int, frame: Any) -> None:
    """A signal handler ending the run as Ctrl-C does, by :func:`interrupt`."""
    interrupt()


def check() -> None:
    """Raise the interrupt held since the last check, if one is (a run checks before each frame and after the last)."""
    global _held
    if _held:
        _held = False
        raise KeyboardInterrupt


def ctrl_c_ignored() -> bool:
    """True where the command was started with Ctrl-C ignored (a shell's ``&``): it then stays ignored everywhere."""
    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def install(ctrl_c: bool = True) -> None:
    """Hold interrupts that land in finalisers; with ``ctrl_c``, take Ctrl-C by :func:`on_signal` where Python's
    own handler has it (an ignored Ctrl-C, as a shell's ``&`` leaves it, stays ignored)."""
    sys.unraisablehook = _unraisable
    if ctrl_c and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, on_signal)


def _compiling() -> bool:
    """True while this thread holds numba's compiler lock (compiling, or loading a kernel from its cache)."""
    lock = sys.modules.get("numba.core.compiler_lock")  # (numba not imported: nothing compiles)
    return lock is not None and lock.global_compiler_lock.is_locked()


def _unraisable(unraisable: Any) -> None:
    """An interrupt raised inside a finaliser is held, not printed; anything else is reported as Python would."""
    global _held
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
        _held = True
        return
    _default_unraisable(unraisable)
