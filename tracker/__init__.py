"""Depth-aware SORT trackers: pure numpy/scipy, no I/O. Each ``step`` returns a ``StepRecord``."""

from .record import Death, StageRecord, StepRecord
from .registry import DEFAULT_TRACKER, TRACKERS, make_config, make_tracker
from .tracker import DESCRIPTOR_COLUMNS, Tracker

__all__ = [
    "DEFAULT_TRACKER",
    "DESCRIPTOR_COLUMNS",
    "TRACKERS",
    "Death",
    "StageRecord",
    "StepRecord",
    "Tracker",
    "make_config",
    "make_tracker",
]
