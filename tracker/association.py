"""Association: the stages that pair predicted tracks with detections, and what they decided, in one place.

A stage is a cost matrix and a gate over some tracks and some detections, solved by the gated
Hungarian assignment (``assignment``) and recorded as a ``record.StageRecord``. The depth tracker
runs several, each on what the earlier ones left (``StageSpec``: its stages are data, ``run_cascade``
runs them); SORT and the seed variants run one IoU stage (``iou_box_stage``, also the fused SORT's).
``Predicted`` and ``Measurement`` are what a stage may look at; ``Association`` is what the loop gets back.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .boxes import IMAGE_BOX
from . import costs
from .assignment import Assignment, gated_assignment, sort_assignment, sparse_sort_assignment
from .record import StageRecord, stage_record


@dataclass(frozen=True)
class Predicted:
    """What association may look at: the prior of every live track."""

    ids: np.ndarray
    x: np.ndarray
    P: np.ndarray
    boxes: np.ndarray  #: (N, 6) predicted descriptor boxes
    time_since_update: np.ndarray
    confirmed: np.ndarray
    last_boxes: np.ndarray | None = None  #: (N, 6) each track's last matched detection
    #: (N, k) what the model keeps of each track beyond its filter (``TrackModel.memory_names``), e.g. a
    #: running test of its innovations; (N, 0) for a model that keeps nothing
    memory: np.ndarray | None = None
    last_scores: np.ndarray | None = None  #: (N,) the confidence of each track's last matched detection
    #: (N, r) each track's predicted motion-mode probabilities (IMM, the modes in the model's order); None with one mode
    mode_prior: np.ndarray | None = None


@dataclass(frozen=True)
class Measurement:
    """The detections in a model's measurement space: ``z`` (M, m) and its noise ``R``.

    ``R`` is shared (m, m) or per detection (M, m, m). A NaN component of ``z`` is not observed
    (a foot above the horizon, a pixel without depth): updates leave that part of the state alone.
    """

    z: np.ndarray
    R: np.ndarray

    def noise(self, cols: np.ndarray) -> np.ndarray:
        return self.R if self.R.ndim == 2 else self.R[cols]


@dataclass(frozen=True)
class Association:
    """Result of all stages: matched rows/cols (into ``Predicted`` and the detections)."""

    stages: tuple[StageRecord, ...]
    track_rows: np.ndarray
    det_cols: np.ndarray
    costs: np.ndarray
    stage_of_match: np.ndarray
    unmatched_dets: np.ndarray  #: in the order new tracks are created
    #: the unmatched detections that start tracks, in that order; None: all of ``unmatched_dets``
    births: np.ndarray | None = None
    #: figures the model wants a debugger to plot (e.g. an adaptive noise scale), by name
    diagnostics: dict[str, float] | None = None
    #: per match, whether another track could have had that detection (None: unknown, treat as yes)
    contested: np.ndarray | None = None
    #: (N, k) the model's memory of every predicted track after this frame (None: unchanged)
    memory: np.ndarray | None = None

    @classmethod
    def single(cls, stage: StageRecord, a: Assignment) -> Association:
        """A one-stage association (SORT and the seed variants): that stage's pairs and leftovers."""
        matched = stage.cost[a.track_rows, a.det_cols]
        return cls((stage,), a.track_rows, a.det_cols, matched, np.zeros(len(a.track_rows), dtype=np.int64), a.unmatched_dets)

    @classmethod
    def cascade(cls, matches: Sequence[StageMatch], unmatched_dets: np.ndarray, births: np.ndarray | None = None,
                diagnostics: dict[str, float] | None = None, memory: np.ndarray | None = None) -> Association:
        """Several stages run one after another, each on what the earlier ones left (the depth tracker)."""
        return cls(
            tuple(s.record for s in matches),
            np.concatenate([s.track_rows for s in matches]), np.concatenate([s.det_cols for s in matches]),
            np.concatenate([s.record.matched_costs for s in matches]),
            np.concatenate([np.full(len(s.track_rows), i, np.int64) for i, s in enumerate(matches)]),
            unmatched_dets, births=births, diagnostics=diagnostics,
            contested=np.concatenate([s.contested for s in matches]), memory=memory,
        )


@dataclass(frozen=True)
class StageMatch:
    """What one stage of a cascade decided: its record and its pairs as rows of ``Predicted`` and detection columns."""

    record: StageRecord
    track_rows: np.ndarray
    det_cols: np.ndarray
    #: per pair, whether another track had that detection in its gate, or this track another detection
    contested: np.ndarray

    @staticmethod
    def left_over(n_tracks: int, n_dets: int, done: Sequence[StageMatch]) -> tuple[np.ndarray, np.ndarray]:
        """Which tracks and which detections no stage in ``done`` has matched yet, as boolean masks."""
        free_tracks, free_dets = np.ones(n_tracks, dtype=bool), np.ones(n_dets, dtype=bool)
        for s in done:
            free_tracks[s.track_rows] = False
            free_dets[s.det_cols] = False
        return free_tracks, free_dets



@dataclass(frozen=True)
class StageSpec:
    """One stage of a cascade, as data: which tracks meet which detections, by which boxes and thresholds.

    ``tracks`` selects among the tracks still free (``"confirmed"``: confirmed ones; ``"recent"``: confirmed
    and matched a frame ago; ``"lost"``: confirmed and coasting longer; ``"tentative"``: not confirmed yet);
    ``dets`` among the detections still free (``"high"`` or ``"low"`` score). ``boxes`` is what a track is
    compared by: its ``"predicted"`` box or the box it was ``"last_seen"`` with.
    """

    name: str
    tracks: str
    dets: str
    iou_threshold: float
    boxes: str = "predicted"
    #: pairs judged in metres need this IoU (None: the model's own rule)
    metric_min_iou: float | Callable[[], float] | None = None
    #: both boxes grown by this fraction of their width and height on every side before their IoU (C-BIoU's buffer)
    buffer: float = 0.0
    #: only tracks whose image speed is at least this fraction of their box height a frame may match (0: any)
    min_speed: float = 0.0


#: a stage's cost matrix and gate over tracks ``rows`` and detections ``cols``
StageCosts = Callable[[StageSpec, np.ndarray, np.ndarray, np.ndarray | None], tuple[np.ndarray, np.ndarray, str, str]]


def _track_selection(pred: Predicted, which: str) -> np.ndarray:
    if which == "confirmed":
        return pred.confirmed
    if which == "recent":
        return pred.confirmed & (pred.time_since_update <= 1)
    if which == "lost":
        return pred.confirmed & (pred.time_since_update > 1)
    if which == "tentative":
        return ~pred.confirmed
    raise ValueError(f"unknown track selection {which!r}")


def match_stage(name: str, label: str, gate: str, pred: Predicted, rows: np.ndarray, cols: np.ndarray,
                cost: np.ndarray, allowed: np.ndarray) -> StageMatch:
    """Solve one stage's gated assignment and record it; a match is contested when another pair was open to either side."""
    a = gated_assignment(cost, allowed)
    contested = (allowed.sum(axis=0)[a.det_cols] > 1) | (allowed.sum(axis=1)[a.track_rows] > 1)
    record = stage_record(name, label, gate, pred.ids[rows], cols, cost, allowed, a.track_rows, a.det_cols)
    return StageMatch(record, rows[a.track_rows], cols[a.det_cols], contested)


def run_cascade(specs: Sequence[StageSpec], pred: Predicted, high: np.ndarray, low: np.ndarray, stage_costs: StageCosts,
                after: Callable[[StageMatch], None] | None = None) -> list[StageMatch]:
    """Run ``specs`` in order, each on the tracks and detections the earlier ones left; ``stage_costs`` gives each
    stage's ``(cost, allowed, label, gate)`` and ``after`` sees each stage's match (e.g. to adapt a model)."""
    n, m = len(pred.ids), len(high)
    done: list[StageMatch] = []
    for spec in specs:
        if spec.boxes == "last_seen" and pred.last_boxes is None:
            continue
        free_tracks, free_dets = StageMatch.left_over(n, m, done)
        rows = np.flatnonzero(free_tracks & _track_selection(pred, spec.tracks))
        cols = np.flatnonzero(free_dets & (high if spec.dets == "high" else low))
        boxes = pred.last_boxes if spec.boxes == "last_seen" else None
        cost, allowed, label, gate = stage_costs(spec, rows, cols, boxes)
        done.append(match_stage(spec.name, label, gate, pred, rows, cols, cost, allowed))
        if after is not None:
            after(done[-1])
    return done


# -- SORT's one IoU stage (sort2d, the seed variants, the fused SORT) ------------------------

def iou_stage(
    pred: Predicted,
    dets: np.ndarray,
    iou: np.ndarray,
    threshold: float,
    label: str,
) -> Association:
    """SORT's one-stage IoU association wrapped as a record (cost = 1 - IoU)."""
    return _stage_record(pred, dets, sort_assignment(iou, threshold), 1.0 - iou, iou >= threshold, threshold, label)


def _stage_record(
    pred: Predicted, dets: np.ndarray, a: Assignment, cost: np.ndarray, allowed: np.ndarray, threshold: float, label: str
) -> Association:
    stage = stage_record("iou", f"1 - {label}", f"{label} >= {threshold:g}", pred.ids, np.arange(len(dets)), cost, allowed, a.track_rows, a.det_cols)
    return Association.single(stage, a)


def iou_box_stage(pred: Predicted, dets: np.ndarray, threshold: float, volume: bool) -> Association:
    """SORT's association on image IoU, or on the descriptor boxes' volume IoU with ``volume``.

    With many boxes, only pairs that overlap along image x are scored (every other IoU is exactly
    0) and the association works on those pairs; the recorded matrices are the same as dense ones.
    """
    label = "IoU3D" if volume else "IoU"
    tracks, boxes = pred.boxes[:, IMAGE_BOX], dets[:, IMAGE_BOX]
    shape = (len(tracks), len(boxes))
    if shape[0] * shape[1] <= costs.SPARSE_PAIRS or threshold <= 0:
        iou = costs.iou_3d(pred.boxes, dets[:, :6]) if volume else costs.iou_2d(tracks, boxes)
        return iou_stage(pred, dets, iou, threshold, label)
    rows, cols = costs.iou_2d_candidates(tracks, boxes)
    if volume:
        values = costs.iou_3d_pairs(pred.boxes[rows], dets[cols, :6])
    else:
        values = costs.iou_2d_pairs(tracks[rows], boxes[cols])
    a = sparse_sort_assignment(shape, rows, cols, values, threshold)
    if a is None:
        iou = np.zeros(shape)
        iou[rows, cols] = values
        return iou_stage(pred, dets, iou, threshold, label)
    cost = np.ones(shape)
    cost[rows, cols] = 1.0 - values
    allowed = np.zeros(shape, bool)
    allowed[rows, cols] = values >= threshold
    return _stage_record(pred, dets, a, cost, allowed, threshold, label)


