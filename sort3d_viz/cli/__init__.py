"""The ``sort3d-viz`` command line: one module per command, each parsing its options and calling the library.

``common`` holds the typer app and what the commands share; importing this package registers them.
"""

from . import bench, diff, evaluate, events, export, run, sweep, synth, trackers, tune, view  # noqa: F401  (each registers its command)
from .common import RECORDINGS_DIR, app, fail, readable_help
from .run import run_name

readable_help(app)

__all__ = ["RECORDINGS_DIR", "app", "fail", "run_name"]
