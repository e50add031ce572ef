"""Streams one tracker's decisions, and the events its analysis found, into a recording: the tracker's state (boxes,
predictions, covariances, matches, trails, the cost table, lifecycle, each track's life and history) here, the media,
the events and the top view through their own layers (``media_layer``, ``event_layer``, ``top_view_layer``)."""

from __future__ import annotations

import contextlib
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from tracker.boxes import IMAGE_BOX
from tracker import StepRecord

from ..id_lookup import among
from ..interpolation import interpolate_rows, unreported_matches
from ..events import Event, EventDetector
from ..outputs import OutputError
from ..sink import Sink
from ..sources.frames import Frame, FrameNeeds, SequenceInfo
from . import layout as L
from .columns import Strips, colours_array, xyxy
from .cost_table import cost_markdown
from .event_layer import EVENT_FIELDS, EventLayer
from .file import RecordingFile, RecordingOptions
from .geometry import boxes_in_camera, covariance_ellipsoids, ellipse_half_sizes, ellipsoid_axes, in_front_of_camera
from .lane_log import LaneLog
from .media_layer import MediaLayer
from .palette import track_colour
from .top_view_layer import TopViewLayer
from .track_life import TRACKS, TrackLives
from .track_stats import TRACK_STATS, TrackHistories
from .trails import rows_of, trails


_GREY, _WHITE = (200, 200, 200), (255, 255, 255)  # detections, ground truth
_CHECK_EVERY = 50  #: frames between checks that the recording is still being written (a full disk)
__all__ = ["EVENT_FIELDS", "RecordingSink"]


class RecordingSink(Sink):
    """Streams one tracker's decisions, and the events they cause, into a recording."""

    def __init__(self, target: Path | RecordingFile, info: SequenceInfo | None = None, tracker: str = "", options: RecordingOptions = RecordingOptions()) -> None:
        if not isinstance(target, RecordingFile):
            if info is None:
                raise ValueError("a RecordingSink on a path needs the sequence info")
            target = RecordingFile(Path(target), info, [tracker], options)
        self.file = target
        self.shares = target.add_lane()  #: this lane logs what all lanes share: camera, frames, depth maps
        self.tracker = tracker
        self.lane = tracker if target.compare else ""
        self.info, self.options, self.camera = target.info, target.options, target.camera
        self.out = LaneLog(target, self.lane)
        self.lives = TrackLives()  #: each track's life, written out as one document per track when the lane closes
        self.histories = TrackHistories(self.info.fps)  #: each track's time series, sent when it ends
        self.media = MediaLayer(self.out)
        self.events = EventLayer(self.out, tracker, self.camera, self.lives)
        self.top_view = TopViewLayer(self.out, self.camera, self.shares)
        # per frame: reported ids, their image feet and 3D centres (NaN without depth)
        # (3D centres in the world frame when the camera moves, so trails stay put while it turns)
        self._trail: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=self.options.trail_frames)
        self._det_centres = np.empty((0, 3))  # this frame's back-projected detections and predictions
        self._pred_centres = np.empty((0, 3))
        self._unchecked = 0  # frames since the file was last checked for a full disk
        self._reported: list[np.ndarray] = []  #: with ``options.interpolate``: each frame's reported rows (frame, id, x, y, w, h)
        self._held: list[np.ndarray] = []  #: ... and its matches not reported (``interpolation.unreported_matches``)
        self._log_static()

    @property
    def needs(self) -> FrameNeeds:  # type: ignore[override]
        """The frames and depth maps, where the recording stores them."""
        return FrameNeeds(images=self.options.log_images, depth=self.options.log_depth)

    def start(self, analysis: EventDetector) -> None:
        """Draw the events of the lane's analysis, which the pipeline feeds before each frame reaches us."""
        self.events.start(analysis)

    def log(self, path: str, *args, **kwargs) -> None:
        self.out.log(path, *args, **kwargs)

    def _log_static(self) -> None:
        cam = self.camera
        if self.shares:
            self.log(L.WORLD, rr.ViewCoordinates.RFU if self.file.posed else rr.ViewCoordinates.RDF, static=True)
            if not self.info.camera_moves:  # a moving camera's pose is logged every frame instead
                self.log(L.CAMERA, rr.Transform3D(translation=cam.centre, mat3x3=cam.rotation_world_to_camera.T), static=True)
            self.log(L.IMAGE, rr.Pinhole(image_from_camera=cam.K, resolution=[cam.width, cam.height], image_plane_distance=1.5), static=True)
            self.log(L.DEPTH, rr.EncodedDepthImage.from_fields(meter=1000.0, colormap="turbo"), static=True)
        for root, names in ((L.STATS, L.STAT_NAMES), (L.EVENT_STATS, L.EVENT_COUNTERS)):
            for name in names:
                label = f"{self.tracker} {name.replace('_', ' ')}" if self.lane else name.replace("_", " ")
                colour = L.LANE_COLOURS[self.file.trackers.index(self.tracker) % len(L.LANE_COLOURS)] if self.lane else L.SERIES_COLOURS[name]
                self.log(f"{root}/{name}", rr.SeriesLines(names=label, colors=colour), static=True)
        # Styling that never changes is static; the per-frame data goes out as columns.
        styles = {
            L.DETECTIONS_2D: rr.Boxes2D.from_fields(radii=0.75, show_labels=False, colors=_GREY),
            L.TRUTH_2D: rr.Boxes2D.from_fields(radii=0.5, show_labels=False, colors=_WHITE),
            L.PREDICTIONS_2D: rr.Boxes2D.from_fields(radii=0.5, show_labels=False),
            L.TRACKS_2D: rr.Boxes2D.from_fields(radii=1.5),
            L.COVARIANCE_2D: rr.Ellipses2D.from_fields(show_labels=False),
            L.DETECTIONS_3D: rr.Boxes3D.from_fields(show_labels=False, colors=_GREY),
            L.TRUTH_3D: rr.Boxes3D.from_fields(radii=0.004, show_labels=False, colors=_WHITE),
            L.PREDICTIONS_3D: rr.Boxes3D.from_fields(radii=0.005, show_labels=False),
            L.TRACKS_3D: rr.Boxes3D.from_fields(radii=0.01),
            L.COVARIANCE_3D: rr.Ellipsoids3D.from_fields(show_labels=False, fill_mode="MajorWireframe"),
            L.TRAJECTORIES_2D: rr.LineStrips2D.from_fields(show_labels=False),
            L.TRAJECTORIES_3D: rr.LineStrips3D.from_fields(show_labels=False),
            L.MATCHES_2D: rr.LineStrips2D.from_fields(radii=1.0, show_labels=False),
            L.MATCHES_3D: rr.LineStrips3D.from_fields(radii=0.01),
            L.MARKERS_2D: rr.Points2D.from_fields(radii=8.0),
            L.MARKERS_3D: rr.Points3D.from_fields(radii=0.12),
            L.FEET_3D: rr.Points3D.from_fields(radii=-3.0, colors=_GREY, show_labels=False),
            L.DETECTION_NOISE_3D: rr.Ellipsoids3D.from_fields(colors=_GREY, show_labels=False, fill_mode="MajorWireframe", line_radii=-0.5),
            L.GATES_3D: rr.Ellipsoids3D.from_fields(show_labels=False, fill_mode="MajorWireframe", line_radii=-0.75),
        }
        for path, style in styles.items():
            self.log(path, style, static=True)

    # -- per frame -------------------------------------------------------------------------
    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        self.out.frame = frame.index
        self.events.log_run_facts_early()
        # Per-frame data goes through the column buffer, which carries its own times; the stream's
        # clock is set only for the few rows logged directly (``LaneLog.log_at``).
        if frame.warning:
            self._add(L.EVENTS, rr.TextLog, 1, text=[f"frame {frame.index}: {frame.warning}"], level=["WARN"])
        self.media.on_frame(frame, self.shares)
        self._log_detections(descriptors)
        self._log_truth(frame)
        self._log_predictions(record)
        self._log_tracks(descriptors, record)
        self._log_matches(descriptors, record)
        self._add(L.COST_TABLE, rr.TextDocument, 1, text=[cost_markdown(record)], media_type=["text/markdown"])
        self._log_lifecycle(record)
        self.lives.add(record)
        for ended in self.histories.add(record, self.media.pose):
            self._send_history(*ended)
        self.events.on_frame(frame, descriptors, record)
        self.top_view.on_frame(record, self._det_centres, self.events.recent, self.media.pose)  # after the events: their tracks' gates
        stats = {
            "tracks_alive": len(self._alive(record)),
            "detections": len(descriptors),
            "matches": len(record.matched_track_ids),
            "births": len(record.births),
            "deaths": len(record.deaths),
        }
        stats.update(record.diagnostics)  # the tracker's own figures, e.g. its adaptive motion noise
        for name, value in stats.items():
            self._add(f"{L.STATS}/{name}", rr.Scalars, 1, scalars=np.array([float(value)]))
        opt = self.options
        if opt.live_url:  # live: every frame
            self.out.cols.flush()
        else:
            self.out.cols.flush_due(opt.series_batch, opt.batch_bytes)
        self._unchecked += 1
        if self._unchecked >= _CHECK_EVERY or opt.live_url:
            self._unchecked = 0
            self.file.check_written()  # a full disk stops the run here (before Rerun's queue fills), not after the last frame

    def _add(self, path: str, archetype: Any, n: int, **components: Any) -> None:
        self.out.add(path, archetype, n, **components)

    def _log_detections(self, desc: np.ndarray) -> None:
        labels = [f"d{i} {c:.2f}" for i, c in enumerate(desc[:, 6].tolist())]
        centres, half = xyxy(desc[:, IMAGE_BOX])
        self._add(L.DETECTIONS_2D, rr.Boxes2D, len(desc), centers=centres, half_sizes=half, labels=labels)  # grey: static style
        has_z = np.isfinite(desc[:, [2, 5]]).all(axis=1)
        all_c3, all_h3 = boxes_in_camera(self.camera, desc[:, :6])
        self._det_centres = all_c3  # the match lines start from these
        c3, h3 = all_c3[has_z], all_h3[has_z]
        labels_3d = labels if has_z.all() else [labels[i] for i in np.flatnonzero(has_z)]
        self._add(L.DETECTIONS_3D, rr.Boxes3D, int(has_z.sum()), centers=c3, half_sizes=h3, labels=labels_3d)

    def _log_truth(self, frame: Frame) -> None:
        if frame.truth is None:
            return
        t = frame.truth
        centres, half = xyxy(t.boxes)
        labels = [f"gt {i} vis {v:.2f}" for i, v in zip(t.ids.tolist(), t.visibility.tolist())]
        self._add(L.TRUTH_2D, rr.Boxes2D, len(t.ids), centers=centres, half_sizes=half, labels=labels)  # white: static style
        if t.centres_cam is not None and len(t.centres_cam) == len(t.ids):
            # Ground truth in 3D: the annotated box back-projected at the person's true depth.
            z = t.centres_cam[:, 2]
            boxes = np.column_stack([t.boxes[:, 0], t.boxes[:, 1], z - 0.25, t.boxes[:, 2], t.boxes[:, 3], z + 0.25])
            c3, h3 = boxes_in_camera(self.camera, boxes)
            self._add(L.TRUTH_3D, rr.Boxes3D, len(t.ids), centers=c3, half_sizes=h3, labels=labels)

    def _log_predictions(self, record: StepRecord) -> None:
        opt = self.options
        ids = record.predicted_ids
        n = len(ids)
        cls = self._class_ids(ids)  # colour and "#id" label come from the annotation context
        boxes = record.predicted_boxes
        centres, half = xyxy(boxes[:, IMAGE_BOX])
        self._add(L.PREDICTIONS_2D, rr.Boxes2D, n, centers=centres, half_sizes=half, class_ids=cls)
        if not record.position_axes:  # a peer tracker: its predicted boxes, without a state to draw
            self._pred_centres = np.full((n, 3), np.nan)
            return
        ax = list(record.position_axes)
        means = record.predicted_means[:, ax] if n else np.empty((0, len(ax)))
        covs = record.predicted_covariances[:, ax][:, :, ax] if n else np.empty((0, len(ax), len(ax)))
        self._add(L.COVARIANCE_2D, rr.Ellipses2D, n, centers=means[:, :2].reshape(-1, 2), half_sizes=ellipse_half_sizes(covs[:, :2, :2], opt.confidence).reshape(-1, 2), class_ids=cls)
        c3, h3 = boxes_in_camera(self.camera, boxes)
        self._pred_centres = c3  # the match lines end at these (NaN without depth)
        if record.predicted_points is not None:
            # A metric state: the tracker placed each track in camera metres with its covariance.
            located = np.flatnonzero(np.isfinite(record.predicted_points).all(axis=1))
            h, q = ellipsoid_axes(record.predicted_point_covariances[located], opt.confidence)
            front = in_front_of_camera(record.predicted_points[located], h, q)
            shown = located[front]
            self._add(L.COVARIANCE_3D, rr.Ellipsoids3D, len(shown), centers=record.predicted_points[shown], half_sizes=h[front], quaternions=q[front], class_ids=cls[shown])
            self._add(L.PREDICTIONS_3D, rr.Boxes3D, n, centers=c3, half_sizes=h3, class_ids=cls)
        elif len(ax) == 3:
            c, h, q = covariance_ellipsoids(self.camera, means, covs, opt.confidence)
            front = in_front_of_camera(c, h, q)
            self._add(L.COVARIANCE_3D, rr.Ellipsoids3D, int(front.sum()), centers=c[front], half_sizes=h[front], quaternions=q[front], class_ids=cls[front])
            self._add(L.PREDICTIONS_3D, rr.Boxes3D, n, centers=c3, half_sizes=h3, class_ids=cls)

    def _class_ids(self, ids: np.ndarray) -> np.ndarray:
        return self.out.class_ids(ids)

    @staticmethod
    def _alive(record: StepRecord) -> np.ndarray:
        """The tracks alive after the frame, as the tracker says (older records: derived from births and deaths)."""
        if record.alive_ids is not None:
            return record.alive_ids
        alive = np.concatenate([record.predicted_ids, record.births])
        return alive[~among(alive, record.death_ids)] if record.deaths else alive

    def _output_boxes_with_depth(self, desc: np.ndarray, record: StepRecord) -> np.ndarray:
        """Reported boxes; trackers without depth borrow the depth range of the detection each came from."""
        boxes = record.output_boxes.copy()
        missing = ~np.isfinite(boxes[:, [2, 5]]).all(axis=1)
        if missing.any() and len(record.output_det_indices) == len(boxes):
            det = record.output_det_indices
            take = missing & (det >= 0)
            boxes[np.ix_(take, [2, 5])] = desc[det[take]][:, [2, 5]]
        return boxes

    def _log_tracks(self, desc: np.ndarray, record: StepRecord) -> None:
        cam = self.camera
        ids = record.output_ids
        boxes = self._output_boxes_with_depth(desc, record)
        if self.options.interpolate:
            b = boxes[:, IMAGE_BOX]
            self._reported.append(np.column_stack([np.full(len(ids), record.frame, float), ids, b[:, :2], b[:, 2:] - b[:, :2]]))
            self._held.append(unreported_matches(record, desc))
        centres2, half2 = xyxy(boxes[:, IMAGE_BOX])
        self._add(L.TRACKS_2D, rr.Boxes2D, len(ids), centers=centres2, half_sizes=half2, class_ids=self._class_ids(ids))
        has_z = np.isfinite(boxes[:, [2, 5]]).all(axis=1)
        centres, half = boxes_in_camera(cam, boxes[has_z])
        self._add(L.TRACKS_3D, rr.Boxes3D, int(has_z.sum()), centers=centres, half_sizes=half, class_ids=self._class_ids(ids[has_z]))
        # Trailing trajectories over the last ``trail_frames`` frames of the tracks still alive.
        feet = np.stack([(boxes[:, 0] + boxes[:, 3]) / 2, boxes[:, 4]], axis=1)
        centres_all = np.full((len(ids), 3), np.nan)
        centres_all[has_z] = centres
        pose = self.media.pose
        if pose is not None:
            centres_all = centres_all @ pose[:3, :3].T + pose[:3, 3]
        self._trail.append((ids.copy(), feet, centres_all))
        both = trails(self._trail, self._alive(record))
        if pose is not None:  # back into this frame's camera
            ids3, strips = both[1]
            both = (both[0], (ids3, Strips((strips.points - pose[:3, 3]) @ pose[:3, :3], strips.lengths)))
        for path, kind, (tids, strips) in zip((L.TRAJECTORIES_2D, L.TRAJECTORIES_3D), (rr.LineStrips2D, rr.LineStrips3D), both):
            self._add(path, kind, len(tids), strips=strips, class_ids=self._class_ids(np.asarray(tids, np.int64)))

    def _log_matches(self, desc: np.ndarray, record: StepRecord) -> None:
        # Lines from each matched track's prediction to its detection (a peer tracker shows no predictions).
        predicted = among(record.matched_track_ids, record.predicted_ids)
        rows = rows_of(record.predicted_ids, record.matched_track_ids[predicted])
        dets = record.matched_det_indices[predicted]
        p, d = record.predicted_boxes[rows], desc[dets]
        centre = lambda b: np.stack([(b[:, 0] + b[:, 3]) / 2, (b[:, 1] + b[:, 4]) / 2], axis=1)  # noqa: E731
        ids = record.matched_track_ids[predicted]
        colours = colours_array([track_colour(t) for t in ids])
        names = [st.name for st in record.stages]
        labels = [f"#{t}->d{di} {names[st]} {c:.2f}" if names else f"#{t}->d{di}"  # a peer: no stages or costs to show
                  for t, di, c, st in zip(ids.tolist(), dets.tolist(), record.matched_costs[predicted].tolist(), record.matched_stage[predicted].tolist())]
        self._add(L.MATCHES_2D, rr.LineStrips2D, len(rows), strips=Strips.segments(centre(p), centre(d)), colors=colours, labels=labels)
        pred_centres = self._pred_centres[rows]
        det_centres = self._det_centres[dets]
        ok = np.isfinite(pred_centres).all(axis=1) & np.isfinite(det_centres).all(axis=1)
        self._add(L.MATCHES_3D, rr.LineStrips3D, int(ok.sum()), strips=Strips.segments(pred_centres[ok], det_centres[ok]), colors=colours[ok])

    def _log_lifecycle(self, record: StepRecord) -> None:
        f = record.frame
        lines = [(f"frame {f}: track #{tid} " + (f"born from detection d{di}" if di >= 0 else "first reported (on no detection)"), "DEBUG")
                 for tid, di in zip(record.births.tolist(), record.birth_det_indices.tolist())]
        lines += [(f"frame {f}: track #{tid} confirmed", "INFO") for tid in record.confirmations.tolist()]
        lines += [(f"frame {f}: track #{tid} found again; re-filtered through the gap from a straight path", "DEBUG") for tid in record.reupdated_ids.tolist()]
        lines += [
            (f"frame {f}: track #{d.track_id} " + (f"ended: its last row was frame {f - 1} ({d.hits} rows)" if d.reason == "last_row"
                                                  else f"deleted ({d.reason}, age {d.age}, {d.hits} hits)"), "WARN" if d.reason == "max_age" else "DEBUG")
            for d in record.deaths
        ]
        if lines:
            self._add(L.LIFECYCLE, rr.TextLog, len(lines), text=[t for t, _ in lines], level=[lv for _, lv in lines])

    def mark_avoided(self, switches: list[tuple[Event, list[str]]]) -> None:
        """Mark this lane's ID switches that other trackers avoided, at the frames they happened."""
        self.events.mark_avoided(switches)

    def _send_history(self, tid: int, frames: np.ndarray, rows: np.ndarray) -> None:
        """A track's whole history, one chunk, under ``track_stats/<id>`` (the inspector view names its series)."""
        if len(frames):
            self.out.cols.send(self.out.path(f"{TRACK_STATS}/{tid}"), rr.Scalars, frames, [rows.shape[1]] * len(frames), scalars=rows.ravel())

    def finish(self) -> None:
        """The run is complete: send what is buffered and check it was written (raises OutputError on a full disk)."""
        for open_track in self.histories.rest():
            self._send_history(*open_track)
        self.out.cols.flush()
        if self.options.interpolate and self._reported:
            self._log_filled()
        self.file.check_written()

    def _log_filled(self) -> None:
        """Boxes ``--interpolate`` filled into the tracks' gaps, at their frames, labelled as filled."""
        rows, filled = interpolate_rows(np.concatenate(self._reported), self.options.max_gap, self.options.interpolate,  # type: ignore[arg-type]
                                        np.concatenate(self._held))
        rows = rows[filled]
        for frame in np.unique(rows[:, 0]).astype(int).tolist():
            r = rows[rows[:, 0] == frame]
            ids = r[:, 1].astype(np.int64)
            self.out.log_at(frame, L.FILLED_2D, rr.Boxes2D(
                array=r[:, 2:6], array_format=rr.Box2DFormat.XYWH, class_ids=self._class_ids(ids),
                labels=[f"#{i} filled" for i in ids.tolist()], radii=0.75))

    def close(self, outcome: str = "done") -> None:
        with contextlib.suppress(OutputError):  # a file that can no longer be written (a full disk): its write_error says so
            for open_track in self.histories.rest():  # (a run cut short: the tracks alive at its end)
                self._send_history(*open_track)
            self.out.cols.flush()
        if self.file.write_error is None:  # ... and it is sent nothing more
            self.events.log_run_facts()  # the final count
            self.top_view.close(self.media.pose)
            if self.lives.ids:  # static: a track's whole life reads the same at any frame
                self.log(TRACKS, rr.AnyValues(life=self.lives.documents()), static=True)
            if self.shares:
                self.media.close()
        self.file.release(outcome)
