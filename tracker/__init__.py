"""Depth-aware SORT trackers: numpy/scipy (numba for hot loops, each beside its numpy reference), no I/O. Each ``step`` returns a ``StepRecord``."""

from .record import Death, StageRecord, StepRecord
from .depth import DepthConfig
from .registry import DEFAULT_TRACKER, TRACKERS, TrackerSpec, make_config, make_tracker
from .seed3d import Euclid3DConfig, IoU3DConfig
from .sort2d import Sort2DConfig
from .tracker import DESCRIPTOR_COLUMNS, Tracker

__all__ = [
    "DEFAULT_TRACKER",
    "DESCRIPTOR_COLUMNS",
    "DepthConfig",
    "Euclid3DConfig",
    "IoU3DConfig",
    "Sort2DConfig",
    "TRACKERS",
    "Death",
    "StageRecord",
    "StepRecord",
    "Tracker",
    "TrackerSpec",
    "make_config",
    "make_tracker",
]
