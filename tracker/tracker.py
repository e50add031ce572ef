"""The tracking loop shared by every tracker: predict, compensate, associate, update, birth, report, delete.

What differs between trackers (measurement, noise, box conversion, association) lives in a
``TrackModel``; the loop itself knows only arrays and the frame's ``View`` (its geometry, if any).
Each ``step`` returns a ``StepRecord``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import numpy as np

from .errors import TrackerInputError
from .boxes import IMAGE_BOX, moved_points
from . import imm, input_check, kalman
from .lifecycle import Counters, LifecycleConfig
from .motion import MotionModel
from .association import Association, Measurement, Predicted, StageMatch  # noqa: F401  (the loop's inputs and outputs)
from .record import Death, StageRecord, StepRecord, step_record
from .track_motion import TrackMotionConfig, box_centres, image_motion_from_tracks
from .view import NO_VIEW, View

#: Columns of a detection descriptor row, as in the seed report.
DESCRIPTOR_COLUMNS = ("x_min", "y_min", "z_min", "x_max", "y_max", "z_max", "confidence")


#: no image is this many pixels across and nobody is this many metres away; past it the filter's
#: arithmetic (areas, and their squares in the covariances) would overflow, so such a box is refused
MAX_COORDINATE = 1e8
_CHECKED_2D = IMAGE_BOX  #: descriptor columns that must be finite (the box) ...
_CHECKED_DEPTH = [0, 1, 2, 3, 4, 5]  #: ... and the depth range too, for a tracker that uses it


def _complement(n: int, taken: np.ndarray) -> np.ndarray:
    """``0..n-1`` without ``taken``, ascending."""
    free = np.ones(n, dtype=bool)
    free[taken] = False
    return free.nonzero()[0]


def loop_record(
    *, frame: int, state_names: tuple[str, ...], position_axes: tuple[int, ...], pred_ids: np.ndarray, pred_means: np.ndarray,
    pred_covs: np.ndarray, pred_boxes: np.ndarray, stages: tuple[StageRecord, ...], rows: np.ndarray, cols: np.ndarray,
    matched_costs: np.ndarray, matched_stage: np.ndarray, n_dets: int, is_missed: np.ndarray, new_ids: np.ndarray, born: np.ndarray,
    confirmations: np.ndarray, deaths: list[Death], n_tracks: int, order: np.ndarray, out_ids: np.ndarray, out_boxes: np.ndarray,
    out_scores: np.ndarray, alive_ids: np.ndarray, reupdated_ids: np.ndarray | None = None,
    located: tuple[np.ndarray, np.ndarray] | None = None, out_located: tuple[np.ndarray, np.ndarray] | None = None,
    diagnostics: dict[str, float] | None = None, det_located: tuple[np.ndarray, np.ndarray] | None = None,
    gates: np.ndarray | None = None, modes: tuple[np.ndarray, tuple[str, ...]] | None = None,
) -> StepRecord:
    """The one way a step's decisions become its record (the shared loop's and a fused step's): matched
    ``rows`` of the prediction and detection ``cols``, the ``born`` detections (the last of the ``n_tracks``
    rows before deletions), the reported rows ``order``; what follows from them is worked out here."""
    det_of_row = np.full(n_tracks, -1, np.int64)  # the detection each row took (-1: a hidden track shown at its prediction)
    det_of_row[rows] = cols
    det_of_row[n_tracks - len(born):] = born
    return step_record(
        frame=frame, state_names=state_names, position_axes=position_axes,
        predicted_ids=pred_ids, predicted_means=pred_means, predicted_covariances=pred_covs, predicted_boxes=pred_boxes,
        stages=stages, matched_track_ids=pred_ids[rows], matched_det_indices=cols, matched_costs=matched_costs, matched_stage=matched_stage,
        unmatched_det_indices=_complement(n_dets, cols), unmatched_track_ids=pred_ids[is_missed],
        births=new_ids, birth_det_indices=born, confirmations=confirmations, deaths=tuple(deaths),
        output_ids=out_ids, output_boxes=out_boxes, output_scores=out_scores, output_det_indices=det_of_row[order],
        reupdated_ids=np.empty(0, np.int64) if reupdated_ids is None else reupdated_ids,
        predicted_points=None if located is None else located[0],
        predicted_point_covariances=None if located is None else located[1],
        output_points=None if out_located is None else out_located[0],
        diagnostics=diagnostics or {}, alive_ids=alive_ids,
        detection_points=None if det_located is None else det_located[0],
        detection_point_covariances=None if det_located is None else det_located[1], gate_covariances=gates,
        predicted_mode_probabilities=None if modes is None else modes[0], mode_names=() if modes is None else modes[1],
    )


class TrackModel(Protocol):
    """What a tracker variant supplies to the shared loop."""

    #: the variant's settings (a dataclass); ``type(model)(model.config)`` builds the same model afresh
    config: Any
    #: whether a track found again after a gap is re-updated through it (OC-SORT's observation-centric re-update)
    reupdate_after_gap: bool
    #: how the image motion is read off the tracks in frames whose view gives none (None: it is not)
    track_motion: TrackMotionConfig | None
    #: detections at least this confident place the tracks that image motion is read from
    high_score: float
    motion: MotionModel
    lifecycle: LifecycleConfig
    uses_depth: bool
    position_names: tuple[str, ...]
    #: names of what the model keeps of each track beyond its filter (read in ``Predicted.memory``,
    #: returned in ``Association.memory``); empty for a model that keeps nothing
    memory_names: tuple[str, ...]

    def measure(self, dets: np.ndarray, view: View) -> Measurement: ...
    def initiate(self, meas: Measurement, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def initial_memory(self, n: int) -> np.ndarray:
        """``(n, len(memory_names))``: what a new track's memory starts as."""
        ...
    def process_noise(self, x: np.ndarray, memory: np.ndarray) -> np.ndarray: ...
    def before_predict(self, x: np.ndarray) -> np.ndarray: ...
    def compensate(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]: ...
    def compensate_observations(self, last_dets: np.ndarray, memory: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
        """The tracks' last detections ``(N, 7)`` and remembered observations carried along with the camera too."""
        ...
    def boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray: ...
    def output_boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray: ...
    def camera_points(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray] | None: ...
    def detection_points(self, meas: Measurement, view: View) -> tuple[np.ndarray, np.ndarray] | None:
        """Each detection's metric position and noise in camera metres, ``(M, 3)`` and ``(M, 3, 3)`` (None: no metres)."""
        ...
    def gate_regions(self, pred: Predicted, view: View) -> np.ndarray | None:
        """``(N, 3, 3)`` in camera metres: each track's metric gate as the covariance whose one-sigma ellipsoid it is
        (None: the model gates in no metres)."""
        ...
    def associate(self, pred: Predicted, dets: np.ndarray, meas: Measurement) -> Association: ...
    def occluded(self, x: np.ndarray, last_dets: np.ndarray, matched: np.ndarray, missed: np.ndarray, view: View) -> np.ndarray:
        """Which of the ``missed`` tracks are hidden behind ``matched`` ones (they may coast longer)."""
        ...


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

    #: whether each frame's descriptors are tested by the compiled kernel (``input_check``) or its numpy reference
    compiled_input_check = False

    def __init__(self, model: TrackModel, name: str = "", kalman_filter: KalmanFilter | None = None) -> None:
        self.model = model
        self.name = name
        self.kalman_filter: KalmanFilter = kalman if kalman_filter is None else kalman_filter  # type: ignore[assignment]
        self._clear()

    def reset(self) -> None:
        """Forget every track and start numbering ids from 1 again (a new sequence, same settings).

        The model is rebuilt from its config too, so adaptive state (the depth tracker's noise
        scale) starts afresh: after ``reset`` the tracker gives what a new one would.
        """
        self.model = type(self.model)(self.model.config)
        self._clear()

    def _clear(self) -> None:
        model = self.model
        n = model.motion.dim_x
        self.x = np.empty((0, n))
        self.P = np.empty((0, n, n))
        self.last_dets = np.empty((0, 7))
        # Each track's posterior and measurement at its last update, for re-updates through a gap.
        self.obs_x, self.obs_P = np.empty((0, n)), np.empty((0, n, n))
        self.obs_z = np.empty((0, model.motion.dim_z))
        self.memory = model.initial_memory(0)
        # Motion modes (IMM): one filter per mode and each track's mode probabilities (x and P then follow them).
        self.modes = imm.ModeStates(model.noise_modes, n) if model.noise_modes is not None else None
        self.counters = Counters()
        self.frame_count = 0
        self._next_id = 1
        names = model.motion.state_names
        self._position_axes = tuple(names.index(p) for p in model.position_names)

    @property
    def ids(self) -> np.ndarray:
        return self.counters.ids.copy()

    def _validate(self, dets: np.ndarray, frame: int) -> np.ndarray:
        dets = np.ascontiguousarray(dets, dtype=float)
        if dets.size == 0:
            return np.empty((0, 7))
        if dets.ndim != 2 or dets.shape[1] != 7:
            raise TrackerInputError(f"frame {frame}: detections must be (M, 7) descriptors {DESCRIPTOR_COLUMNS}, got {dets.shape}")
        # The good path in one test (compiled where the step is fast enough for it to count); the checks below
        # find the row and say why only when it fails.
        fit = input_check.descriptors_fit if self.compiled_input_check else input_check.descriptors_fit_reference
        if fit(dets, self.model.uses_depth, MAX_COORDINATE):
            return dets
        size = np.abs(dets[:, _CHECKED_DEPTH if self.model.uses_depth else _CHECKED_2D])
        largest = size.max()  # NaN and inf make the largest non-finite
        if not np.isfinite(largest):
            bad = ~np.isfinite(size).all(axis=1)
            raise TrackerInputError(f"frame {frame}: detection row {int(np.flatnonzero(bad)[0])} has a non-finite box or depth")
        if largest > MAX_COORDINATE:
            far = (size > MAX_COORDINATE).any(axis=1)
            raise TrackerInputError(f"frame {frame}: detection row {int(np.flatnonzero(far)[0])} lies beyond {MAX_COORDINATE:g} (pixels or metres): not a box in an image")
        if self.model.uses_depth and ((dets[:, 2] + dets[:, 5]) <= 0).any():
            behind = (dets[:, 2] + dets[:, 5]) <= 0
            raise TrackerInputError(f"frame {frame}: detection row {int(np.flatnonzero(behind)[0])} has depth {dets[behind][0, 2]:g}..{dets[behind][0, 5]:g}: "
                             "depth is metres in front of the camera (give NaN depth and --depth none, or use_depth=False, for 2D boxes)")
        if (dets[:, 3:5] <= dets[:, 0:2]).any():
            degenerate = (dets[:, 3] <= dets[:, 0]) | (dets[:, 4] <= dets[:, 1])
            raise TrackerInputError(f"frame {frame}: detection row {int(np.flatnonzero(degenerate)[0])} has zero width or height")
        return dets

    def step(self, dets: np.ndarray, frame: int | None = None, view: View | None = None) -> StepRecord:
        """Advance one frame with ``dets`` (M, 7) descriptors and return what was decided.

        ``view`` is what is known of the camera in this frame (ground plane, pose, image motion).
        """
        frame = self.frame_count + 1 if frame is None else frame
        dets = self._validate(dets, frame)  # before anything changes: a refused frame leaves the tracker as it was
        self.frame_count += 1
        view = NO_VIEW if view is None else view
        model, c = self.model, self.counters
        deaths: list[Death] = []
        track_motion: dict[str, float] = {}

        # Predict every live track together, then carry the predictions along with the camera.
        if len(c):
            if self.modes is not None:
                self.modes.predict(model, self.kalman_filter, self.memory)
            else:
                x = model.before_predict(self.x)
                self.x, self.P = self.kalman_filter.predict(x, self.P, model.motion.F, model.process_noise(x, self.memory))
            view, track_motion = self._motion_from_tracks(view, dets)
            self._compensate(view)
            c.on_predict()
        with np.errstate(invalid="ignore"):
            pred_boxes = model.boxes(self.x, self.last_dets, view)
        invalid = ~np.isfinite(pred_boxes[:, IMAGE_BOX]).all(axis=1)
        if invalid.any():
            deaths += [
                Death(int(c.ids[i]), "invalid_prediction", int(c.age[i]), int(c.hits[i])) for i in np.flatnonzero(invalid)
            ]
            self._keep(~invalid)
            pred_boxes = pred_boxes[~invalid]
        mode_prior = ((self.modes.prior.copy(), self.modes.modes.names)
                      if self.modes is not None and len(self.modes.prior) == len(c.ids) else None)
        pred = Predicted(c.ids.copy(), self.x.copy(), self.P.copy(), pred_boxes, c.time_since_update.copy(), c.confirmed.copy(),
                         self.last_dets[:, :6].copy(), self.memory.copy(), self.last_dets[:, 6].copy(),
                         None if mode_prior is None else mode_prior[0])
        located = model.camera_points(pred.x, pred.P, view)
        gates = model.gate_regions(pred, view)

        # Associate and update the matched tracks.
        meas = model.measure(dets, view)
        det_located = model.detection_points(meas, view)
        assoc = model.associate(pred, dets, meas)
        rows, cols = assoc.track_rows, assoc.det_cols
        if assoc.memory is not None:
            self.memory = assoc.memory
        reupdated = np.empty(0, np.int64)
        if len(rows):
            H = model.motion.H
            if self.modes is not None:
                self.x[rows], self.P[rows] = self.modes.update(rows, meas.z[cols], meas.noise(cols), H, self.kalman_filter,
                                                               kalman.unobserved_as_prior)
            else:
                z, R = kalman.unobserved_as_prior(meas.z[cols], meas.noise(cols), self.x[rows] @ H.T)
                self.x[rows], self.P[rows] = self.kalman_filter.update(self.x[rows], self.P[rows], z, H, R)
            if self.reupdates:
                reupdated = self._reupdate(rows, pred.time_since_update[rows], meas.z[cols], meas.noise(cols))
                if self.modes is not None and len(reupdated):  # every mode starts again from the re-filtered estimate
                    self.modes.restart(reupdated, self.x[reupdated], self.P[reupdated])
                self.obs_x[rows], self.obs_P[rows], self.obs_z[rows] = self.x[rows], self.P[rows], meas.z[cols]
            c.on_update(rows, assoc.contested)
            self.last_dets[rows] = dets[cols]
        is_missed = np.ones(len(c), bool)
        is_missed[rows] = False
        missed = np.flatnonzero(is_missed)
        if len(missed):
            hidden = model.occluded(self.x, self.last_dets, rows, missed, view)
            c.on_miss(missed, hidden)

        # Births, in the association's order so that ids are handed out as the original SORT does.
        born = assoc.unmatched_dets if assoc.births is None else assoc.births
        new_ids = np.arange(self._next_id, self._next_id + len(born), dtype=np.int64)
        self._next_id += len(born)
        if len(born):
            x0, P0 = model.initiate(meas, born)
            self.x = np.concatenate([self.x, x0])
            self.P = np.concatenate([self.P, P0])
            self.last_dets = np.concatenate([self.last_dets, dets[born]])
            self.memory = np.concatenate([self.memory, model.initial_memory(len(born))])
            if self.modes is not None:
                self.modes.add(x0, P0)
            if self.reupdates:
                self.obs_x, self.obs_P = np.concatenate([self.obs_x, x0]), np.concatenate([self.obs_P, P0])
                self.obs_z = np.concatenate([self.obs_z, meas.z[born]])
            c.add(new_ids)

        # Report, then delete what has expired.
        c.refresh_confirmed(model.lifecycle)
        reported = c.reported(model.lifecycle, self.frame_count)
        confirmations = c.ids[reported & ~c.reported_once]
        c.reported_once |= reported
        order = np.flatnonzero(reported)[::-1]  # newest first, as SORT returns them
        out_boxes = model.output_boxes(self.x[order], self.last_dets[order], view)
        out_located = model.camera_points(self.x[order], self.P[order], view)
        out_scores = self.last_dets[order, 6]
        out_ids = c.ids[order]
        n_tracks = len(c)  # rows before deletions, births last
        too_old, tentative = c.expired(model.lifecycle)
        for mask, reason in ((too_old, "max_age"), (tentative, "tentative_miss")):
            deaths += [Death(int(c.ids[i]), reason, int(c.age[i]), int(c.hits[i])) for i in np.flatnonzero(mask)]
        if (too_old | tentative).any():
            self._keep(~(too_old | tentative))

        return loop_record(
            frame=frame, state_names=model.motion.state_names, position_axes=self._position_axes,
            pred_ids=pred.ids, pred_means=pred.x, pred_covs=pred.P, pred_boxes=pred.boxes,
            stages=assoc.stages, rows=rows, cols=cols, matched_costs=assoc.costs, matched_stage=assoc.stage_of_match,
            n_dets=len(dets), is_missed=is_missed, new_ids=new_ids, born=born, confirmations=confirmations, deaths=deaths,
            n_tracks=n_tracks, order=order, out_ids=out_ids, out_boxes=out_boxes, out_scores=out_scores, alive_ids=c.ids.copy(),
            reupdated_ids=pred.ids[reupdated], located=located, out_located=out_located,
            diagnostics={**(assoc.diagnostics or {}), **track_motion},
            det_located=det_located, gates=gates, modes=mode_prior,
        )

    @property
    def reupdates(self) -> bool:
        """Whether tracks found again after a gap are re-updated through it (OC-SORT); the model says."""
        return bool(self.model.reupdate_after_gap)

    def _motion_from_tracks(self, view: View, dets: np.ndarray) -> tuple[View, dict[str, float]]:
        """The view with the image motion read off the tracks (:mod:`tracker.track_motion`) where it has none
        and the model reads it, and what the debugger plots of it: the shift in pixels and how many tracks agreed."""
        config = self.model.track_motion
        if config is None or view.image_motion is not None:
            return view, {}
        c = self.counters
        recent = np.flatnonzero(c.confirmed & (c.time_since_update == 0))  # matched in the last frame
        x = self.modes.estimate()[0] if self.modes is not None else self.x
        with np.errstate(invalid="ignore"):
            pred = self.model.boxes(x[recent], self.last_dets[recent], view)[:, IMAGE_BOX]
        pred = pred[np.isfinite(pred).all(axis=1)]
        confident = dets[dets[:, 6] >= self.model.high_score][:, IMAGE_BOX]
        A, agreed = image_motion_from_tracks(pred, confident, config)
        shift = 0.0
        if A is not None:  # how far the fit moves the tracks it was read from, in pixels (its scale included)
            centres = box_centres(pred)
            shift = float(np.median(np.hypot(*(moved_points(centres, A) - centres).T)))
        figures = {"image_shift_from_tracks": shift, "tracks_agreeing_on_shift": float(agreed)}
        return (view if A is None else dataclasses.replace(view, image_motion=A)), figures

    def _compensate(self, view: View) -> None:
        """Carry the predictions along with the camera, and the stored last observations too (in one call),
        so that a re-update interpolates in today's frame. With motion modes, each mode's estimate moves and
        the track's prediction is then its likeliest mode's."""
        model, n = self.model, len(self.x)
        self.last_dets, self.memory = model.compensate_observations(self.last_dets, self.memory, view)
        if self.modes is not None:
            self.modes.compensate(model, view)
            self.x, self.P = self.modes.estimate()
        if not self.reupdates:
            if self.modes is None:
                self.x, self.P = model.compensate(self.x, self.P, view)
            return
        m = model.motion.dim_z
        as_state = np.zeros_like(self.obs_x)
        as_state[:, :m] = np.nan_to_num(self.obs_z)
        if self.modes is not None:  # the predictions have moved already
            x, P = model.compensate(np.concatenate([self.obs_x, as_state]), np.concatenate([self.obs_P, self.obs_P]), view)
            x, P = np.concatenate([self.x, x]), np.concatenate([self.P, P])
        else:
            x, P = model.compensate(np.concatenate([self.x, self.obs_x, as_state]), np.concatenate([self.P, self.obs_P, self.obs_P]), view)
        self.x, self.P = x[:n], P[:n]
        self.obs_x, self.obs_P = x[n:2 * n], P[n:2 * n]
        self.obs_z = np.where(np.isfinite(self.obs_z), x[2 * n:, :m], np.nan)

    def _reupdate(self, rows: np.ndarray, gaps: np.ndarray, z: np.ndarray, R: np.ndarray) -> np.ndarray:
        """OC-SORT's observation-centric re-update: a track matched after coasting ``g >= 2`` frames is
        filtered again from its last observation through ``g - 1`` virtual observations on the straight
        line to the new one, so its velocity is not the one coasting left it with. Returns the rows re-updated."""
        model, kf, H = self.model, self.kalman_filter, self.model.motion.H
        R = np.broadcast_to(R, (len(rows),) + R.shape[-2:])
        done = []
        for g in np.unique(gaps[gaps >= 2]):
            sel = np.flatnonzero(gaps == g)
            r = rows[sel]
            x, P, z0, z1 = self.obs_x[r], self.obs_P[r], self.obs_z[r], z[sel]
            for j in range(1, int(g) + 1):
                x = model.before_predict(x)
                x, P = kf.predict(x, P, model.motion.F, model.process_noise(x, self.memory[r]))
                zj = z1 if j == g else z0 + (z1 - z0) * (j / g)
                zj, Rj = kalman.unobserved_as_prior(zj, R[sel], x @ H.T)
                x, P = kf.update(x, P, zj, H, Rj)
            self.x[r], self.P[r] = x, P
            done.append(r)
        return np.concatenate(done) if done else np.empty(0, np.int64)

    def _keep(self, mask: np.ndarray) -> None:
        self.x, self.P, self.last_dets, self.memory = self.x[mask], self.P[mask], self.last_dets[mask], self.memory[mask]
        if self.modes is not None:
            self.modes.keep(mask)
        if self.reupdates:
            self.obs_x, self.obs_P, self.obs_z = self.obs_x[mask], self.obs_P[mask], self.obs_z[mask]
        self.counters.keep(mask)
