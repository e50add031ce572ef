"""What a lane runs: our ``Tracker``, a peer (``peers.PeerTracker``) or a results file replayed
(``replay.ResultsLane``); the pipeline, the recording and the scoring see only this."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from tracker import StepRecord
from tracker.view import View


class LaneTracker(Protocol):
    """One lane's tracker: a name for its tables and files, and a step that returns the record of each frame."""

    name: str

    def step(self, dets: np.ndarray, frame: int | None = None, view: View | None = None) -> StepRecord:
        """Track one frame's ``(M, 7)`` descriptors and say what was decided (see ``tracker.StepRecord``)."""
        ...
