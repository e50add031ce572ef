"""sort3d-viz: a depth-aware SORT tracker and a Rerun debugger for its association decisions."""

__version__ = "0.1.0"
