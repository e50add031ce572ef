"""The ``sort3d-viz`` command: the typer app behind a guard, so a Ctrl-C at any moment is one line, not a
traceback — while the libraries are still loading too (a second or so, before the app can catch it)."""

from __future__ import annotations

import sys


def main() -> None:
    """Import and run the CLI; an interrupt before it takes over ends with exit 130 as everywhere else."""
    try:
        from .cli import app

        app()
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        raise SystemExit(130) from None
