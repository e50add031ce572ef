"""The one-way pipeline: source -> detections + depth -> descriptors -> tracker step -> sinks.

Sinks get every frame with its descriptors and the tracker's record; they are closed even when
the run fails or is interrupted, so a recording always holds what was done.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from tracker import StepRecord, Tracker

from .clear_mot import IdentityMatcher
from .descriptors import DescriptorConfig, build_descriptors
from .frames import Frame, SequenceInfo, Source
from .motchallenge import result_rows


class Sink(Protocol):
    """Receives each frame after tracking."""

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None: ...
    def close(self) -> None: ...


@dataclass
class ResultsWriter:
    """MOTChallenge result rows, one file per run, written as frames arrive."""

    path: Path

    def __post_init__(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", encoding="utf-8")

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        rows = result_rows(frame.index, record.output_ids, record.output_boxes[:, [0, 1, 3, 4]], record.output_scores)
        if rows:
            self._fh.write("\n".join(rows) + "\n")

    def close(self) -> None:
        self._fh.close()


@dataclass
class TruthScorer:
    """Online CLEAR-MOT identity bookkeeping for the run summary (when ground truth exists)."""

    matcher: IdentityMatcher = field(default_factory=IdentityMatcher)
    frames_with_truth: int = 0

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        if frame.truth is None:
            return
        self.frames_with_truth += 1
        self.matcher.update(frame.index, frame.truth.ids, frame.truth.boxes, record.output_ids, record.output_boxes[:, [0, 1, 3, 4]])

    def close(self) -> None:
        pass


@dataclass
class RunSummary:
    sequence: SequenceInfo
    tracker: str
    frames: int
    tracks: int
    id_switches: int | None
    completed: bool


def run_tracker(
    source: Source,
    tracker: Tracker,
    sinks: Sequence[Sink] = (),
    descriptor_config: DescriptorConfig = DescriptorConfig(),
    use_depth_maps: bool = True,
    progress: Callable[[Iterable[Frame]], Iterable[Frame]] | None = None,
) -> RunSummary:
    """Track every frame of ``source``; always closes the sinks."""
    scorer = TruthScorer()
    all_sinks = [*sinks, scorer]
    frames = 0
    ids: set[int] = set()
    completed = False
    iterator: Iterable[Frame] = source.frames()
    if progress is not None:
        iterator = progress(iterator)
    try:
        for frame in iterator:
            desc = build_descriptors(frame.detections, frame.depth if use_depth_maps else None, descriptor_config)
            record = tracker.step(desc, frame=frame.index)
            for sink in all_sinks:
                sink.on_frame(frame, desc, record)
            frames += 1
            ids.update(int(i) for i in record.output_ids)
        completed = True
    finally:
        for sink in all_sinks:
            sink.close()
    return RunSummary(
        sequence=source.info,
        tracker=tracker.name,
        frames=frames,
        tracks=len(ids),
        id_switches=len(scorer.matcher.switches) if scorer.frames_with_truth else None,
        completed=completed,
    )
