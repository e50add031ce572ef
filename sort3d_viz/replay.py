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
from scipy.optimize import linear_sum_assignment

from tracker import StepRecord
from tracker.costs import iou_2d
from tracker.record import Death
from tracker.view import View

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
    """A results file behind our ``step``: each frame's rows come back as the record's output."""

    #: boxes are the file's own numbers: events match them as they are (see ``EventDetector``)
    reports_file_boxes = True

    def __init__(self, name: str, results: TrackResults, first_frame: int = 1) -> None:
        self.name = name
        self.results = results
        self._span = results.spans()
        self._born: set[int] = set()
        self._dead: set[int] = set()
        self._hits: dict[int, int] = {}
        self.first_frame = first_frame

    @classmethod
    def open(cls, spec: str, info: SequenceInfo, fmt: str = "mot", seq_name: str | None = None) -> ResultsLane:
        """The lane ``results:PATH`` names for one sequence; raises ResultsError naming the file and line."""
        path = results_file(spec, info, seq_name)
        return cls(lane_label(spec), read_results(path, info.length, fmt, info.first_frame), info.first_frame)

    def reset(self) -> None:
        self._born.clear()
        self._dead.clear()
        self._hits.clear()

    def step(self, dets: np.ndarray, frame: int | None = None, view: View | None = None) -> StepRecord:
        """The file's rows of ``frame``: reported boxes, the detections they sit on, births and ends."""
        if frame is None:
            raise ValueError("a results lane needs the frame number")
        dets = np.asarray(dets, float).reshape(-1, 7)
        rows = self.results.rows_of(frame)
        ids, xyxy, scores = self.results.ids[rows], self.results.boxes[rows], self.results.scores[rows]
        det_of = _sits_on(xyxy, dets[:, [0, 1, 3, 4]])
        boxes = np.full((len(ids), 6), np.nan)
        boxes[:, [0, 1, 3, 4]] = xyxy
        on = det_of >= 0
        boxes[np.ix_(on, [2, 5])] = dets[det_of[on]][:, [2, 5]]  # the detection's depth, where it has one
        births = np.array([i for i in ids.tolist() if i not in self._born], np.int64)
        self._born.update(births.tolist())
        for i in ids.tolist():
            self._hits[i] = self._hits.get(i, 0) + 1
        ended = [i for i, (first, last) in self._span.items() if last < frame and i in self._born and i not in self._dead]
        self._dead.update(ended)
        deaths = tuple(Death(i, "last_row", self._span[i][1] - self._span[i][0] + 1, self._hits.get(i, 0)) for i in sorted(ended))
        alive = np.array(sorted(i for i, (first, last) in self._span.items() if first <= frame <= last), np.int64)
        used = det_of[on]
        none = np.empty(0, np.int64)
        return StepRecord(
            frame=frame, state_names=(), position_axes=(), predicted_ids=none, predicted_means=np.empty((0, 0)),
            predicted_covariances=np.empty((0, 0, 0)), predicted_boxes=np.empty((0, 6)), stages=(),
            matched_track_ids=ids[on], matched_det_indices=used, matched_costs=np.zeros(len(used)),
            matched_stage=np.zeros(len(used), np.int64), unmatched_det_indices=np.setdiff1d(np.arange(len(dets)), used),
            unmatched_track_ids=none, births=births, birth_det_indices=np.array([det_of[ids.tolist().index(b)] for b in births.tolist()], np.int64),
            confirmations=births, deaths=deaths, output_ids=ids, output_boxes=boxes, output_scores=scores,
            output_det_indices=det_of, alive_ids=alive,
        )


def _sits_on(boxes: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """For each box, the detection it sits on (one to one, IoU >= DETECTION_IOU), else -1."""
    out = np.full(len(boxes), -1, np.int64)
    if not len(boxes) or not len(dets):
        return out
    iou = iou_2d(boxes, dets)
    r, c = linear_sum_assignment(-iou)
    ok = iou[r, c] >= DETECTION_IOU
    out[r[ok]] = c[ok]
    return out
