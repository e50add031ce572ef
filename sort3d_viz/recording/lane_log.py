"""What every layer of a lane's recording writes through: the lane's entity paths, its column buffer and the
frame being logged, so that media, tracker state, events and the top view each keep to their own module."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import layout as L
from .columns import ColumnBuffer
from .file import RecordingFile


class LaneLog:
    """One lane's writer into its recording file (entities under the lane's folder in comparison runs)."""

    def __init__(self, file: RecordingFile, lane: str) -> None:
        self.file, self.rec, self.lane = file, file.rec, lane
        self.cols = ColumnBuffer(self.rec, file.info.first_frame, file.info.fps, before_send=file.reserve)
        self.frame = file.info.first_frame  #: the frame being logged

    def path(self, path: str) -> str:
        """Where ``path`` lives for this lane."""
        return L.lane_path(self.lane, path)

    def log(self, path: str, *args: Any, **kwargs: Any) -> None:
        """Log directly (static rows, or at the stream's clock)."""
        self.rec.log(self.path(path), *args, **kwargs)

    def log_at(self, frame: int, path: str, *args: Any) -> None:
        """Log one row directly at ``frame`` (on both timelines)."""
        self.rec.set_time("frame", sequence=frame)
        self.rec.set_time("time", duration=(frame - self.file.info.first_frame) / self.file.info.fps)
        self.log(path, *args)

    def add(self, path: str, archetype: Any, n: int, **components: Any) -> None:
        """This frame's ``n`` instances of ``path`` into the column buffer."""
        self.cols.add(self.frame, self.path(path), archetype, n, **components)

    def class_ids(self, ids: np.ndarray) -> np.ndarray:
        """Track ids as the annotation context's class ids (colour and ``#id`` label)."""
        return self.file.class_ids(ids)

