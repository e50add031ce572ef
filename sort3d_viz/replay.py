"""Any tracker's results file as a lane: its rows replayed frame by frame behind our ``step``.

``-t results:PATH`` turns a MOTChallenge or KITTI results file (or a folder of them, one per
sequence, ``<folder>/<seq>.txt`` or TrackEval's ``<folder>/data/<seq>.txt``) into a lane beside our
trackers. Each frame's record reports the file's boxes exactly as written and says which of the
frame's detections each box sits on (IoU >= ``DETECTION_IOU``, one to one), so the unused ones
show; a new id is a birth, an id's last row is followed by its death (``last_row``), and the ids
whose rows span the frame count as alive. Nothing else of the tracker's internals is known, so
its events are explained from the frame data (see ``events.EventDetector._reported_cause``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tracker.boxes import IMAGE_BOX
from tracker import StepRecord
from tracker.record import Death, reported_record
from tracker.view import View

from .clear_mot import iou_matches
from .sources.frames import SequenceInfo
from .sources.results import ResultsError, TrackResults, read_results

#: lane kinds given as ``results:PATH``
PREFIX = "results:"
#: a reported box sits on a detection when they overlap this much
DETECTION_IOU = 0.5


def is_results_lane(name: str) -> bool:
    return name.startswith(PREFIX)


def results_file(spec: str, info: SequenceInfo, seq_name: str | None = None) -> Path:
    """The results file a ``results:PATH`` lane reads for one sequence (``seq_name`` for KITTI's ``0001``)."""
    path = Path(spec[len(PREFIX):] if spec.startswith(PREFIX) else spec)
    if not path.exists():
        raise ResultsError(f"{path}: no such results file or folder")
    if path.is_file():
        return path
    names = [n for n in (info.name, seq_name) if n]
    for folder in (path, path / "data"):
        for n in names:
            if (folder / f"{n}.txt").is_file():
                return folder / f"{n}.txt"
    raise ResultsError(f"{path}: holds no results of {info.name} (looked for {' or '.join(f'{n}.txt' for n in names)} in it and in data/)")


def lane_label(spec: str) -> str:
    """A short lane name for a results file: its tracker's folder (``…/MoTT/data/X.txt`` -> ``MoTT``) or its stem."""
    path = Path(spec[len(PREFIX):] if spec.startswith(PREFIX) else spec).resolve()
    folder = path if path.is_dir() else path.parent
    if folder.name == "data":
        return folder.parent.name
    return folder.name if path.is_dir() else path.stem


class ResultsLane:
    """A results file behind our ``step``: each frame's rows come back as the record's output.

    Its boxes are the file's own numbers, so the pipeline has events match them as they are (see
    ``EventDetector``). Everything is read off the file, frame by frame in order: an id's first row is its birth, the
    frame after its last row its end, and the ids whose rows span the frame are alive.
    """

    def __init__(self, name: str, results: TrackResults, first_frame: int = 1) -> None:
        self.name = name
        self.results = results
        self.first_frame = first_frame
        spans = results.spans()
        ids, rows = np.unique(results.ids, return_counts=True)
        self._first = {i: f for i, (f, _) in spans.items()}
        self._last = {i: last for i, (_, last) in spans.items()}
        self._rows = dict(zip(ids.tolist(), rows.tolist()))

    @classmethod
    def open(cls, spec: str, info: SequenceInfo, fmt: str = "mot", seq_name: str | None = None) -> ResultsLane:
        """The lane ``results:PATH`` names for one sequence; raises ResultsError naming the file and line."""
        path = results_file(spec, info, seq_name)
        return cls(lane_label(spec), read_results(path, info.length, fmt, info.first_frame), info.first_frame)

    def reset(self) -> None:
        """Nothing to forget: every frame is read off the file."""

    def step(self, dets: np.ndarray, frame: int | None = None, view: View | None = None) -> StepRecord:
        """The file's rows of ``frame``: reported boxes, the detections they sit on, births and ends."""
        if frame is None:
            raise ValueError("a results lane needs the frame number")
        dets = np.asarray(dets, float).reshape(-1, 7)
        ids, xyxy, scores = self.results.frame(frame)
        det_of = np.full(len(ids), -1, np.int64)
        on_box, on_det = iou_matches(xyxy, dets[:, IMAGE_BOX], DETECTION_IOU)
        det_of[on_box] = on_det
        boxes = np.full((len(ids), 6), np.nan)
        boxes[:, IMAGE_BOX] = xyxy
        on = det_of >= 0
        boxes[np.ix_(on, [2, 5])] = dets[det_of[on]][:, [2, 5]]  # the detection's depth, where it has one
        births = np.array([i for i in ids.tolist() if self._first[i] == frame], np.int64)
        deaths = tuple(Death(i, "last_row", last - self._first[i] + 1, self._rows[i]) for i, last in sorted(self._last.items()) if last == frame - 1)
        alive = np.array(sorted(i for i, last in self._last.items() if self._first[i] <= frame <= last), np.int64)
        return reported_record(frame, len(dets), ids, boxes, scores, det_of, births=births, deaths=deaths, alive_ids=alive)
