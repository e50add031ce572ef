"""The tracking loop shared by every tracker: predict, associate, update, birth, report, delete.

What differs between trackers (measurement, noise, box conversion, association) lives in a
``TrackModel``; the loop itself knows only arrays. Each ``step`` returns a ``StepRecord``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import kalman
from .lifecycle import Counters, LifecycleConfig
from .motion import MotionModel
from .record import Death, StageRecord, StepRecord

#: Columns of a detection descriptor row, as in the seed report.
DESCRIPTOR_COLUMNS = ("x_min", "y_min", "z_min", "x_max", "y_max", "z_max", "confidence")


@dataclass(frozen=True)
class Predicted:
    """What association may look at: the prior of every live track."""

    ids: np.ndarray
    x: np.ndarray
    P: np.ndarray
    boxes: np.ndarray  #: (N, 6) predicted descriptor boxes
    time_since_update: np.ndarray
    confirmed: np.ndarray


@dataclass(frozen=True)
class Association:
    """Result of all stages: matched rows/cols (into ``Predicted`` and the detections)."""

    stages: tuple[StageRecord, ...]
    track_rows: np.ndarray
    det_cols: np.ndarray
    costs: np.ndarray
    stage_of_match: np.ndarray
    unmatched_dets: np.ndarray  #: in the order new tracks are created


class TrackModel(Protocol):
    """What a tracker variant supplies to the shared loop."""

    motion: MotionModel
    lifecycle: LifecycleConfig
    uses_depth: bool
    position_names: tuple[str, ...]

    def measure(self, dets: np.ndarray) -> np.ndarray: ...
    def initiate(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def process_noise(self, x: np.ndarray) -> np.ndarray: ...
    def measurement_noise(self, x: np.ndarray, dets: np.ndarray) -> np.ndarray: ...
    def before_predict(self, x: np.ndarray) -> np.ndarray: ...
    def boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray: ...
    def associate(self, pred: Predicted, dets: np.ndarray, z: np.ndarray) -> Association: ...


class KalmanFilter(Protocol):
    """The filter arithmetic the loop needs, over stacked tracks; :mod:`tracker.kalman` is the default.

    Swappable so that a different implementation (e.g. a per-track reference) runs the very same
    tracker: shapes as in :mod:`tracker.kalman`, noise shared ``(d, d)`` or per track ``(N, d, d)``.
    """

    def predict(self, x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def update(
        self, x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...


class Tracker:
    """Multi-object tracker; feed it one frame of descriptors at a time with ``step``."""

    def __init__(self, model: TrackModel, name: str = "", kalman_filter: KalmanFilter | None = None) -> None:
        self.model = model
        self.name = name
        self.kalman_filter: KalmanFilter = kalman if kalman_filter is None else kalman_filter  # type: ignore[assignment]
        n = model.motion.dim_x
        self.x = np.empty((0, n))
        self.P = np.empty((0, n, n))
        self.last_dets = np.empty((0, 7))
        self.counters = Counters()
        self.frame_count = 0
        self._next_id = 1
        names = model.motion.state_names
        self._position_axes = tuple(names.index(p) for p in model.position_names)

    @property
    def ids(self) -> np.ndarray:
        return self.counters.ids.copy()

    def _validate(self, dets: np.ndarray, frame: int) -> np.ndarray:
        dets = np.asarray(dets, dtype=float)
        if dets.size == 0:
            return np.empty((0, 7))
        if dets.ndim != 2 or dets.shape[1] != 7:
            raise ValueError(f"frame {frame}: detections must be (M, 7) descriptors {DESCRIPTOR_COLUMNS}, got {dets.shape}")
        cols = [0, 1, 3, 4] + ([2, 5] if self.model.uses_depth else [])
        bad = ~np.isfinite(dets[:, cols]).all(axis=1)
        if bad.any():
            raise ValueError(f"frame {frame}: detection row {int(np.flatnonzero(bad)[0])} has a non-finite box or depth")
        degenerate = (dets[:, 3] <= dets[:, 0]) | (dets[:, 4] <= dets[:, 1])
        if degenerate.any():
            raise ValueError(f"frame {frame}: detection row {int(np.flatnonzero(degenerate)[0])} has zero width or height")
        return dets

    def step(self, dets: np.ndarray, frame: int | None = None) -> StepRecord:
        """Advance one frame with ``dets`` (M, 7) descriptors and return what was decided."""
        self.frame_count += 1
        frame = self.frame_count if frame is None else frame
        dets = self._validate(dets, frame)
        model, c = self.model, self.counters
        deaths: list[Death] = []

        # Predict every live track together.
        if len(c):
            x = model.before_predict(self.x)
            self.x, self.P = self.kalman_filter.predict(x, self.P, model.motion.F, model.process_noise(x))
            c.on_predict()
        with np.errstate(invalid="ignore"):
            pred_boxes = model.boxes(self.x, self.last_dets)
        invalid = ~np.isfinite(pred_boxes[:, [0, 1, 3, 4]]).all(axis=1)
        if invalid.any():
            deaths += [
                Death(int(c.ids[i]), "invalid_prediction", int(c.age[i]), int(c.hits[i])) for i in np.flatnonzero(invalid)
            ]
            self._keep(~invalid)
            pred_boxes = pred_boxes[~invalid]
        pred = Predicted(c.ids.copy(), self.x.copy(), self.P.copy(), pred_boxes, c.time_since_update.copy(), c.confirmed.copy())

        # Associate and update the matched tracks.
        z = model.measure(dets)
        assoc = model.associate(pred, dets, z)
        rows, cols = assoc.track_rows, assoc.det_cols
        if len(rows):
            self.x[rows], self.P[rows] = self.kalman_filter.update(
                self.x[rows], self.P[rows], z[cols], model.motion.H, model.measurement_noise(self.x[rows], dets[cols])
            )
            c.on_update(rows)
            self.last_dets[rows] = dets[cols]
        is_missed = np.ones(len(c), bool)
        is_missed[rows] = False
        missed = np.flatnonzero(is_missed)
        if len(missed):
            occluded = getattr(model, "occluded", None)
            hidden = occluded(self.x, self.last_dets, rows, missed) if occluded else np.zeros(len(missed), bool)
            c.on_miss(missed, hidden)

        # Births, in the association's order so that ids are handed out as the original SORT does.
        born = assoc.unmatched_dets
        new_ids = np.arange(self._next_id, self._next_id + len(born), dtype=np.int64)
        self._next_id += len(born)
        if len(born):
            x0, P0 = model.initiate(z[born])
            self.x = np.concatenate([self.x, x0])
            self.P = np.concatenate([self.P, P0])
            self.last_dets = np.concatenate([self.last_dets, dets[born]])
            c.add(new_ids)

        # Report, then delete what has expired.
        c.refresh_confirmed(model.lifecycle)
        reported = c.reported(model.lifecycle, self.frame_count)
        confirmations = c.ids[reported & ~c.reported_once]
        c.reported_once |= reported
        order = np.flatnonzero(reported)[::-1]  # newest first, as SORT returns them
        out_boxes = model.boxes(self.x[order], self.last_dets[order])
        out_scores = self.last_dets[order, 6]
        out_ids = c.ids[order]
        too_old, tentative = c.expired(model.lifecycle)
        for mask, reason in ((too_old, "max_age"), (tentative, "tentative_miss")):
            deaths += [Death(int(c.ids[i]), reason, int(c.age[i]), int(c.hits[i])) for i in np.flatnonzero(mask)]
        if (too_old | tentative).any():
            self._keep(~(too_old | tentative))

        matched_ids = pred.ids[rows]
        return StepRecord(
            frame=frame,
            state_names=model.motion.state_names,
            position_axes=self._position_axes,
            predicted_ids=pred.ids,
            predicted_means=pred.x,
            predicted_covariances=pred.P,
            predicted_boxes=pred.boxes,
            stages=assoc.stages,
            matched_track_ids=matched_ids,
            matched_det_indices=cols,
            matched_costs=assoc.costs,
            matched_stage=assoc.stage_of_match,
            unmatched_det_indices=born,
            unmatched_track_ids=pred.ids[is_missed[: len(pred.ids)]],
            births=new_ids,
            birth_det_indices=born,
            confirmations=confirmations,
            deaths=tuple(deaths),
            output_ids=out_ids,
            output_boxes=out_boxes,
            output_scores=out_scores,
        )

    def _keep(self, mask: np.ndarray) -> None:
        self.x, self.P, self.last_dets = self.x[mask], self.P[mask], self.last_dets[mask]
        self.counters.keep(mask)
