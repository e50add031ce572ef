"""What receives a lane's frames after tracking (a recording, a results file, the ground truth gathered to score)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tracker import StepRecord

from .sources.frames import EVERYTHING, Frame, FrameNeeds

if TYPE_CHECKING:  # events.py does not import sinks
    from .events import EventDetector


class Sink:
    """A lane's sink: ``on_frame`` for every frame, ``close`` however the run ended (it is always called).

    ``start`` gets the lane's analysis before the first frame (a sink that draws events keeps it), and
    ``finish`` is called after the last frame of a complete run, while a failure can still fail the run;
    both do nothing unless a sink needs them.
    """

    #: what of each frame this sink uses (all of it unless it says less: the source then reads what is asked)
    needs: FrameNeeds = EVERYTHING

    def start(self, analysis: EventDetector) -> None:
        """The lane's analysis against ground truth, fed before each frame reaches the sink."""

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        raise NotImplementedError

    def finish(self) -> None:
        """The run is complete: write out what is held (it may raise, failing the run)."""

    def close(self, outcome: str = "done") -> None:
        """The run ended: ``done``, ``failed`` or ``interrupted`` (see ``outputs.OUTCOMES``)."""
