"""sort3d-viz: a depth-aware SORT tracker and a Rerun debugger for its association decisions."""

import os
import sys

__version__ = "0.1.0"

# Rerun's native allocator (mimalloc) holds freed pages back for a while before returning them, and
# under a recording's logging pattern that retention grows with the length of the run (issue 14.6,
# benchmarks/long_run.py). Returned at once, resident memory stays flat. Set before Rerun loads;
# a value the user set wins.
os.environ.setdefault("MIMALLOC_PURGE_DELAY", "0")
# OpenCV's own log (a camera it cannot open, the backends it probes: a dozen lines) would come before our one
# line about the same thing. Set before OpenCV loads; OPENCV_LOG_LEVEL=INFO (or any value set) brings it back.
os.environ.setdefault("OPENCV_LOG_LEVEL", "OFF")
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own log: quiet


def _working_folder_off_the_path() -> None:
    """``python -m sort3d_viz ...`` puts the working folder first on the import path (Python's rule for ``-m``),
    so a ``typing.py`` in a dataset folder would run as the command starts; the ``sort3d-viz`` command never
    does that, and neither does ``python -m`` of this package: the folder is taken off while it is located."""
    argv = getattr(sys, "orig_argv", [])
    ran = argv[argv.index("-m") + 1] if "-m" in argv[:-1] else ""
    if sys.argv[:1] == ["-m"] and ran.split(".")[0] == __name__ and sys.path and sys.path[0] in ("", os.getcwd()):
        del sys.path[0]


_working_folder_off_the_path()

__all__ = ["OnlineTracker", "__version__", "show"]


def __getattr__(name: str):
    """``from sort3d_viz import OnlineTracker`` (and ``show``), loaded on first use (the CLI's start does not pay for it)."""
    if name == "OnlineTracker":
        from .online import OnlineTracker

        return OnlineTracker
    if name == "show":
        from .notebook import show

        return show
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
