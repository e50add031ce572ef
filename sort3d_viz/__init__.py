"""sort3d-viz: a depth-aware SORT tracker and a Rerun debugger for its association decisions."""

import os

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
