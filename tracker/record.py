"""Plain records of what a tracker decided in one frame, for debuggers and sinks.

Nothing here refers back to tracker internals: arrays are copies and ids are the reported ids.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np


@dataclass(frozen=True)
class StageRecord:
    """One association pass: its cost matrix (tracks x detections), gate and chosen pairs."""

    name: str
    cost_label: str  #: what a cost value means, e.g. ``"1 - IoU"``
    track_ids: np.ndarray  #: (N,) row ids
    det_indices: np.ndarray  #: (M,) column indices into the frame's detections
    cost: np.ndarray  #: (N, M)
    allowed: np.ndarray  #: (N, M) bool, pairs inside the gate
    gate: str  #: human-readable gate, e.g. ``"IoU >= 0.3"``
    matched_track_ids: np.ndarray  #: (K,)
    matched_det_indices: np.ndarray  #: (K,)
    matched_costs: np.ndarray  #: (K,)


def stage_record(
    name: str, cost_label: str, gate: str, track_ids: np.ndarray, det_indices: np.ndarray,
    cost: np.ndarray, allowed: np.ndarray, rows: np.ndarray, cols: np.ndarray,
) -> StageRecord:
    """The one way a stage is recorded: its matrix over ``track_ids`` x ``det_indices`` and the pairs
    chosen, given as ``rows`` and ``cols`` positions in that matrix."""
    record = object.__new__(StageRecord)  # every field, without the frozen __init__'s per-field setattr (as step_record)
    record.__dict__.update(
        name=name, cost_label=cost_label, track_ids=track_ids, det_indices=det_indices, cost=cost, allowed=allowed,
        gate=gate, matched_track_ids=track_ids[rows], matched_det_indices=det_indices[cols], matched_costs=cost[rows, cols],
    )
    return record


@dataclass(frozen=True)
class Death:
    """A track removed this frame and why (``"max_age"``, ``"tentative_miss"``, ``"invalid_prediction"``)."""

    track_id: int
    reason: str
    age: int
    hits: int


@dataclass(frozen=True)
class StepRecord:
    """Everything one ``Tracker.step`` decided. Boxes are ``[x1, y1, z1, x2, y2, z2]`` (z NaN without depth)."""

    frame: int
    state_names: tuple[str, ...]
    position_axes: tuple[int, ...]  #: state indices of image x, image y and (if tracked) depth
    predicted_ids: np.ndarray  #: (N,) tracks alive before this frame's update
    predicted_means: np.ndarray  #: (N, n) prior means
    predicted_covariances: np.ndarray  #: (N, n, n) prior covariances
    predicted_boxes: np.ndarray  #: (N, 6)
    stages: tuple[StageRecord, ...]
    matched_track_ids: np.ndarray  #: (K,) all stages together
    matched_det_indices: np.ndarray  #: (K,)
    matched_costs: np.ndarray  #: (K,) cost in the stage that matched the pair
    matched_stage: np.ndarray  #: (K,) index into ``stages``
    unmatched_det_indices: np.ndarray  #: detections no track took (some start tracks: ``birth_det_indices``)
    unmatched_track_ids: np.ndarray
    births: np.ndarray  #: ids created this frame
    birth_det_indices: np.ndarray  #: detection each new track started from
    confirmations: np.ndarray  #: ids reported for the first time this frame
    deaths: tuple[Death, ...]
    output_ids: np.ndarray  #: (R,) tracks reported this frame
    output_boxes: np.ndarray  #: (R, 6) reported boxes
    output_scores: np.ndarray = field(default_factory=lambda: np.empty(0))  #: (R,) confidence of the matched detection
    #: (R,) the detection each reported track was matched to (or born from) this frame
    output_det_indices: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    #: (N, 3) each predicted track's position in camera metres, from a metric state (NaN: not located yet)
    predicted_points: np.ndarray | None = None
    #: (N, 3, 3) covariances of ``predicted_points``
    predicted_point_covariances: np.ndarray | None = None
    #: (R, 3) each reported track's filtered position in camera metres (NaN: not located)
    output_points: np.ndarray | None = None
    #: tracks found again after coasting whose filter was re-run through the gap (OC-SORT's re-update)
    reupdated_ids: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    #: figures of the tracker's own state worth plotting (e.g. ``motion_noise_scale``), by name
    diagnostics: dict[str, float] = field(default_factory=dict)
    #: tracks alive after this frame (births in, deletions out); None: the tracker does not say
    alive_ids: np.ndarray | None = None
    #: (M, 3) each detection's metric position in camera metres, as the tracker placed it (NaN: not placed)
    detection_points: np.ndarray | None = None
    #: (M, 3, 3) covariances of ``detection_points`` (the measurement noise)
    detection_point_covariances: np.ndarray | None = None
    #: (N, 3, 3) each predicted track's metric gate around ``predicted_points``: the covariance whose one-sigma
    #: ellipsoid holds the detections (with the noise they would have at the prediction) that pass it (NaN: not
    #: located, or an empty gate)
    gate_covariances: np.ndarray | None = None
    #: (N, r) each predicted track's probability of each motion mode (IMM), named by ``mode_names``; None: one mode
    predicted_mode_probabilities: np.ndarray | None = None
    mode_names: tuple[str, ...] = ()

    def detection_of(self, track_id: int) -> int | None:
        """The detection a reported track was matched to or born from this frame (None: coasting or not reported)."""
        rows = np.flatnonzero(self.output_ids == track_id)
        if rows.size == 0 or len(self.output_det_indices) != len(self.output_ids):
            return None
        d = int(self.output_det_indices[rows[0]])
        return d if d >= 0 else None

    def prediction(self, track_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Prior mean and covariance of one track, by its id."""
        rows = np.flatnonzero(self.predicted_ids == track_id)
        if rows.size == 0:
            raise KeyError(f"track {track_id} was not predicted in frame {self.frame}")
        return self.predicted_means[rows[0]], self.predicted_covariances[rows[0]]

    @property
    def death_ids(self) -> np.ndarray:
        return np.array([d.track_id for d in self.deaths], dtype=np.int64)


_STEP_FIELDS = len(fields(StepRecord))


def step_record(**values: object) -> StepRecord:
    """A ``StepRecord`` of every one of its fields, made without the frozen ``__init__``'s per-field
    ``object.__setattr__`` (5 microseconds of a fused SORT step's 270 went there). Still frozen after."""
    if len(values) != _STEP_FIELDS:
        raise TypeError(f"step_record needs all {_STEP_FIELDS} fields of StepRecord, got {len(values)}")
    record = object.__new__(StepRecord)
    record.__dict__.update(values)
    return record


def reported_record(
    frame: int, n_dets: int, ids: np.ndarray, boxes: np.ndarray, scores: np.ndarray, det_of: np.ndarray,
    predicted_ids: np.ndarray | None = None, predicted_boxes: np.ndarray | None = None,
    births: np.ndarray | None = None, deaths: tuple[Death, ...] = (), alive_ids: np.ndarray | None = None,
) -> StepRecord:
    """The record of a tracker whose internals are not known (a peer library, a results file): what it
    reported — ``ids`` with their ``boxes`` (R, 6) and ``scores``, each on detection ``det_of`` (-1: none) of
    the frame's ``n_dets`` — and whatever else it tells: predicted boxes, births, deaths, the tracks alive.
    There are no stages or costs; alive defaults to the reported ids."""
    ids = np.asarray(ids, np.int64)
    det_of = np.asarray(det_of, np.int64)
    on = det_of >= 0
    used = det_of[on]
    free = np.ones(n_dets, dtype=bool)
    free[used] = False
    none = np.empty(0, np.int64)
    pred_ids = none if predicted_ids is None else np.asarray(predicted_ids, np.int64)
    births = none if births is None else np.asarray(births, np.int64)
    born_at = {int(i): int(d) for i, d in zip(ids.tolist(), det_of.tolist())}
    return StepRecord(
        frame=frame, state_names=(), position_axes=(), predicted_ids=pred_ids,
        predicted_means=np.empty((len(pred_ids), 0)), predicted_covariances=np.empty((len(pred_ids), 0, 0)),
        predicted_boxes=np.empty((0, 6)) if predicted_boxes is None else predicted_boxes, stages=(),
        matched_track_ids=ids[on], matched_det_indices=used, matched_costs=np.zeros(len(used)),
        matched_stage=np.zeros(len(used), np.int64), unmatched_det_indices=np.flatnonzero(free),
        unmatched_track_ids=none, births=births, birth_det_indices=np.array([born_at.get(int(b), -1) for b in births], np.int64),
        confirmations=births, deaths=deaths, output_ids=ids, output_boxes=boxes, output_scores=np.asarray(scores, float),
        output_det_indices=det_of, alive_ids=ids if alive_ids is None else alive_ids,
    )
