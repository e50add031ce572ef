"""The ``sort3d-viz`` command: the typer app behind a guard, so a Ctrl-C at any moment is one line, not a
traceback — while the libraries are still loading too (a second or so, before the app can catch it)."""

from __future__ import annotations

import signal
import sys

from . import interrupts

_interrupted = False  #: a Ctrl-C came while the libraries loaded


def _on_interrupt(signum: int, frame: object) -> None:
    """Python's own Ctrl-C (a KeyboardInterrupt), remembered: inside a C extension's initialisation it surfaces
    as that extension's ImportError ("initialization failed") instead."""
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def main() -> None:
    """Import and run the CLI; an interrupt before it takes over ends with exit 130 as everywhere else."""
    try:
        previous = signal.getsignal(signal.SIGINT)
        if previous is signal.default_int_handler:  # (an ignored Ctrl-C, as a shell's & leaves it, stays ignored)
            signal.signal(signal.SIGINT, _on_interrupt)
        try:
            from .cli import app
        except ImportError:
            if _interrupted:
                raise KeyboardInterrupt from None
            raise
        finally:
            if previous is signal.default_int_handler:
                signal.signal(signal.SIGINT, previous)
        if _interrupted:  # a library took the Ctrl-C for a failed optional import and carried on: it was still a Ctrl-C
            raise KeyboardInterrupt
        interrupts.install()  # from here a Ctrl-C is held while numba compiles, and raised at the next frame
        app()
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        raise SystemExit(130) from None
