"""Streams one tracker's decisions, and the events its analysis found, into a recording."""

from __future__ import annotations

import contextlib
from collections import deque
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import rerun as rr

from tracker.boxes import IMAGE_BOX
from tracker import StepRecord

from ..interpolation import interpolate_rows
from ..events import Event, EventDetector
from ..outputs import OutputError
from ..sink import Sink
from ..sources.frames import Frame, SequenceInfo
from . import layout as L
from .columns import ColumnBuffer, Strips, colours_array, xyxy
from .cost_table import cost_markdown
from .depth_image import depth_millimetres
from .file import RecordingFile, RecordingOptions
from .geometry import boxes_in_camera, chi_scale, covariance_ellipsoids, ellipse_half_sizes, ellipsoid_axes, in_front_of_camera
from .markers import label_positions, person_marks, why_markdown
from .palette import track_colour
from .top_view import field_of_view, view_depth
from .track_life import TRACKS, TrackLives, link_tracks
from .track_stats import HISTORY_STEPS, TRACK_STATS, TrackHistories
from .trails import rows_of, trails


_GREY, _WHITE = (200, 200, 200), (255, 255, 255)  # detections, ground truth
_CHECK_EVERY = 50  #: frames between checks that the recording is still being written (a full disk)
FRAMING_FRAMES = 15  #: the 3D and top views open framed on the people placed in this many first frames with any

#: the fields of an event row in ``events/list`` (plus the tracker's name)
EVENT_FIELDS = ("kind", "gt_id", "track", "old_track", "other_gt", "cause", "u", "v")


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
        self.rec, self.info, self.options, self.camera = target.rec, target.info, target.options, target.camera
        self.analysis = EventDetector()  # replaced by the pipeline's (``start``); its own only when fed directly
        self._fed_analysis = False
        self._facts_logged: bool | None = None  #: run facts logged yet (None), and whether they said there was ground truth
        self._counts = dict.fromkeys(L.EVENT_COUNTERS, 0)
        self._markers: list[Event] = []
        self._recent: list[Event] = []  # events of the last ``marker_frames`` frames, fragmentations included
        # per frame: reported ids, their image feet and 3D centres (NaN without depth)
        # (3D centres in the world frame when the camera moves, so trails stay put while it turns)
        self._trail: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=self.options.trail_frames)
        self._pose: np.ndarray | None = None  #: this frame's camera-to-world pose, when the camera moves
        self._camera_path: list[np.ndarray] = []
        self._last_depth: np.ndarray | None = None
        self._det_centres = np.empty((0, 3))  # this frame's back-projected detections and predictions
        self._pred_centres = np.empty((0, 3))
        self._fov_logged = False
        self._framing_points: list[np.ndarray] = []  #: the people placed in the first frames, to frame the views on
        self.lives = TrackLives()  #: each track's life, written out as one document per track when the lane closes
        self.histories = TrackHistories(self.info.fps)  #: each track's time series, sent when it ends
        self._depth_bytes = 0  # depth map bytes stored so far, and the size of the last one
        self._depth_last = 0
        self._frames_seen = 0
        self._unchecked = 0  # frames since the file was last checked for a full disk
        self._frame = info.first_frame if info is not None else 1
        self._markers_shown = False
        self._last_why = ""  #: the "Why" text last stored
        self._reported: list[np.ndarray] = []  #: with ``options.interpolate``: each frame's reported rows (frame, id, x, y, w, h)
        self.cols = ColumnBuffer(self.rec, before_send=target.reserve)
        self._log_static()

    def start(self, analysis: EventDetector) -> None:
        """Draw the events of the lane's analysis, which the pipeline feeds before each frame reaches us."""
        self.analysis, self._fed_analysis = analysis, True

    def _p(self, path: str) -> str:
        return L.lane_path(self.lane, path)

    def log(self, path: str, *args, **kwargs) -> None:
        self.rec.log(self._p(path), *args, **kwargs)

    def _log_at(self, frame: int, path: str, *args: Any) -> None:
        """Log one row directly at ``frame``."""
        self.rec.set_time("frame", sequence=frame)
        self.log(path, *args)

    def _log_static(self) -> None:
        cam = self.camera
        if self.shares:
            self.log(L.WORLD, rr.ViewCoordinates.RFU if self.file.posed else rr.ViewCoordinates.RDF, static=True)
            if not self.info.camera_moves:  # a moving camera's pose is logged every frame instead
                self.log(L.CAMERA, rr.Transform3D(translation=cam.centre, mat3x3=cam.rotation.T), static=True)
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
        self._frame = frame.index
        self._log_run_facts_early()
        # Per-frame data goes through the column buffer, which carries its own times; the stream's
        # clock is set only for the few rows logged directly (``_log_at``).
        if frame.warning:
            self._add(L.EVENTS, rr.TextLog, 1, text=[f"frame {frame.index}: {frame.warning}"], level=["WARN"])
        if self.shares:
            self._log_frame_media(frame)
        self._pose = frame.camera_to_world
        if frame.camera_to_world is not None and self.shares:
            T = frame.camera_to_world
            self._add(L.CAMERA, rr.Transform3D, 1, translation=T[None, :3, 3], mat3x3=T[None, :3, :3])
            self._camera_path.append(T[:3, 3].copy())
        self._log_detections(descriptors)
        self._log_truth(frame)
        self._log_predictions(record)
        self._log_tracks(descriptors, record)
        self._log_matches(descriptors, record)
        self._add(L.COST_TABLE, rr.TextDocument, 1, text=[cost_markdown(record)], media_type=["text/markdown"])
        self._log_lifecycle(record)
        self.lives.add(record)
        for ended in self.histories.add(record, self._pose):
            self._send_history(*ended)
        self._log_events(frame, descriptors, record)
        self._log_top_view(record)  # after the events: the gates of the tracks in them are drawn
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
            self.cols.flush()
        else:
            self.cols.flush_due(opt.series_batch, opt.batch_bytes)
        self._unchecked += 1
        if self._unchecked >= _CHECK_EVERY or opt.live_url:
            self._unchecked = 0
            self.file.check_written()  # a full disk stops the run here (before Rerun's queue fills), not after the last frame

    def _log_frame_media(self, frame: Frame) -> None:
        """The video frame and the depth map, once per recording whatever the number of lanes."""
        opt = self.options
        self._frames_seen += 1
        if opt.log_images and frame.image_jpeg is not None:
            self._add(L.RGB, rr.EncodedImage, 1, blob=[frame.image_jpeg], media_type=["image/jpeg"])  # as read: no re-encoding
        elif opt.log_images and frame.image is not None:
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, opt.jpeg_quality])
            if ok:
                self._add(L.RGB, rr.EncodedImage, 1, blob=[jpg.tobytes()], media_type=["image/jpeg"])
        if not opt.log_depth or frame.depth is None or frame.depth is self._last_depth:
            return  # a map that did not change (geometry) is stored once
        if self._depth_bytes and self._depth_bytes + self._depth_last > opt.depth_bytes_per_frame * self._frames_seen:
            return  # over budget (maps of a learned model are large): the view keeps the last map a while
        self._last_depth = frame.depth
        # Full resolution so it lines up with the boxes; 16-bit millimetre PNG keeps it compact.
        ok, png = cv2.imencode(".png", depth_millimetres(frame.depth))
        if ok:
            self._depth_bytes += png.nbytes
            self._depth_last = png.nbytes
            self._add(L.DEPTH, rr.EncodedDepthImage, 1, blob=[png.tobytes()], media_type=["image/png"])  # millimetres, turbo: static

    def _add(self, path: str, archetype: Any, n: int, **components: Any) -> None:
        self.cols.add(self._frame, self._p(path), archetype, n, **components)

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
        return self.file.class_ids(ids)

    @staticmethod
    def _alive(record: StepRecord) -> np.ndarray:
        """The tracks alive after the frame, as the tracker says (older records: derived from births and deaths)."""
        if record.alive_ids is not None:
            return record.alive_ids
        alive = np.concatenate([record.predicted_ids, record.births])
        return alive[~np.isin(alive, record.death_ids)] if record.deaths else alive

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
        if self.options.interpolate and len(ids):
            b = boxes[:, IMAGE_BOX]
            self._reported.append(np.column_stack([np.full(len(ids), record.frame, float), ids, b[:, :2], b[:, 2:] - b[:, :2]]))
        centres2, half2 = xyxy(boxes[:, IMAGE_BOX])
        self._add(L.TRACKS_2D, rr.Boxes2D, len(ids), centers=centres2, half_sizes=half2, class_ids=self._class_ids(ids))
        has_z = np.isfinite(boxes[:, [2, 5]]).all(axis=1)
        centres, half = boxes_in_camera(cam, boxes[has_z])
        self._add(L.TRACKS_3D, rr.Boxes3D, int(has_z.sum()), centers=centres, half_sizes=half, class_ids=self._class_ids(ids[has_z]))
        # Trailing trajectories over the last ``trail_frames`` frames of the tracks still alive.
        feet = np.stack([(boxes[:, 0] + boxes[:, 3]) / 2, boxes[:, 4]], axis=1)
        centres_all = np.full((len(ids), 3), np.nan)
        centres_all[has_z] = centres
        pose = self._pose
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
        predicted = np.isin(record.matched_track_ids, record.predicted_ids)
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

    def _log_top_view(self, record: StepRecord) -> None:
        """What the top view adds to the 3D entities: where the tracker placed the detections in metres, the noise of
        those no track took, and the metric gates where a gate decides who is lost (drawing every gate and every
        noise cost a quarter more file); the field of view and the views' framing once the first people are placed."""
        dets = record.detection_points
        framing = self.shares and not self.file.framed
        if not self._fov_logged or framing:  # the first frames only
            located = self._det_centres if dets is None else dets
            placed = located[np.isfinite(located).all(axis=1)]
            if not self._fov_logged and len(placed):
                self._fov_logged = True
                self.log(L.FIELD_OF_VIEW, rr.LineStrips3D([field_of_view(self.camera, view_depth(placed))], colors=[(120, 120, 120)], radii=-1.0), static=True)
            if framing and len(placed):  # the views open on where the first frames' people stand
                self._framing_points.append(placed)
                if len(self._framing_points) >= FRAMING_FRAMES:
                    self.file.frame_views(np.concatenate(self._framing_points), self._pose)
        if dets is not None:
            ok = np.isfinite(dets).all(axis=1)
            self._add(L.FEET_3D, rr.Points3D, int(ok.sum()), positions=dets[ok])
            if record.detection_point_covariances is not None:
                left = record.unmatched_det_indices[ok[record.unmatched_det_indices]]
                if record.stages:  # ... of those some stage weighed (not the boxes below every score threshold)
                    left = left[np.isin(left, np.concatenate([st.det_indices for st in record.stages]))]
                h, q = ellipsoid_axes(record.detection_point_covariances[left], self.options.confidence)
                self._add(L.DETECTION_NOISE_3D, rr.Ellipsoids3D, len(left), centers=dets[left], half_sizes=h, quaternions=q)
        gates, pids = record.gate_covariances, record.predicted_ids
        if gates is not None and record.predicted_points is not None and len(pids):
            # those of the tracks left unmatched or matched only by a recovery stage (low score, last seen), and of the
            # tracks in the events on screen (the track an ID switch left was often matched elsewhere, its gate
            # refusing its person's detection); a track its own stage took at once needs none drawn
            names = [st.name for st in record.stages]
            at_once = [k for k, n in enumerate(names) if n in ("confirmed", "tentative")]
            shown = ~np.isin(pids, record.matched_track_ids[np.isin(record.matched_stage, at_once)])
            shown |= np.isin(pids, [t for e in self._recent for t in (e.track, e.old_track)])
            ok = shown & np.isfinite(gates).all(axis=(1, 2)) & np.isfinite(record.predicted_points).all(axis=1)
            h, q = ellipsoid_axes(gates[ok], 0.5)
            faint = np.column_stack([colours_array([track_colour(t) for t in pids[ok].tolist()]), np.full(int(ok.sum()), 150, np.uint8)])
            self._add(L.GATES_3D, rr.Ellipsoids3D, int(ok.sum()), centers=record.predicted_points[ok], half_sizes=h / chi_scale(0.5, 3),
                      quaternions=q, colors=faint)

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

    def _log_events(self, frame: Frame, desc: np.ndarray, record: StepRecord) -> None:
        """Events against ground truth: WARN lines, structured rows, fading markers and counters."""
        new = self.analysis.latest if self._fed_analysis else self.analysis.update(frame, desc, record)
        if new:
            self._add(L.EVENTS, rr.TextLog, len(new), text=[e.line() for e in new], level=["WARN"] * len(new))
            self._add(L.EVENT_LIST, rr.AnyValues, len(new), **{k: [getattr(e, k) for e in new] for k in EVENT_FIELDS}, tracker=[self.tracker] * len(new))
        for e in new:
            if e.kind in self._counts:
                self._counts[e.kind] += 1
            for t in {e.track, e.old_track}:
                self.lives.note(t, e.frame, e.line().split(": ", 1)[1])
        if frame.truth is not None:
            for name, n in self._counts.items():
                self._add(f"{L.EVENT_STATS}/{name}", rr.Scalars, 1, scalars=np.array([float(n)]))
        # Markers fade out over a few frames so a user stepping through sees where it happened.
        fade = self.options.marker_frames
        self._recent = [e for e in self._recent if frame.index - e.frame < fade] + list(new)
        self._markers = [e for e in self._recent if e.kind != "fragmentation"]
        if self._recent or self._markers_shown:  # once they are gone, one empty row clears them
            self._markers_shown = bool(self._recent)
            why = link_tracks(why_markdown(self._recent), self._p(TRACKS))  # each #id opens its track's life
            if why != self._last_why:  # the viewer shows the last one until the events on screen change
                self._last_why = why
                self._add(L.EVENT_NOW, rr.TextDocument, 1, text=[why], media_type=["text/markdown"])
            self._log_markers(frame.index)

    def _log_markers(self, now: int) -> None:
        """One marker per person above the head, naming every event of theirs on screen, labels kept apart."""
        fade = self.options.marker_frames
        marks = person_marks(self._markers)
        colours = np.array(
            [(*L.MARKER_COLOURS.get(e.kind, (255, 255, 255)), int(255 * (1 - (now - e.frame) / fade))) for e, _ in marks], np.uint8
        ).reshape(-1, 4)
        labels = [label for _, label in marks]
        pts = label_positions(np.array([[e.u, e.v] for e, _ in marks]).reshape(-1, 2), labels, self.camera.width)
        self._add(L.MARKERS_2D, rr.Points2D, len(pts), positions=pts, colors=colours, labels=labels)
        with_depth = np.array([np.isfinite(e.depth) for e, _ in marks], bool)
        m = [e for (e, _), ok in zip(marks, with_depth) if ok]
        p3 = self.camera.backproject(np.array([e.u for e in m]), np.array([e.v for e in m]), np.array([e.depth for e in m])).reshape(-1, 3)
        self._add(L.MARKERS_3D, rr.Points3D, len(m), positions=p3, colors=colours[with_depth] if len(m) else colours[:0], labels=[lab for lab, ok in zip(labels, with_depth) if ok])

    def mark_avoided(self, switches: list[tuple[Event, list[str]]]) -> None:
        """Mark this lane's ID switches that other trackers avoided, at the frames they happened."""
        self.cols.flush()
        for e, others in switches:
            text = f"frame {e.frame}: ID switch of gt {e.gt_id} (#{e.old_track} -> #{e.track}) that {', '.join(others)} avoided"
            self._log_at(e.frame, L.EVENTS, rr.TextLog(text, level="WARN"))
            self._log_at(e.frame, L.EVENT_COMPARE, rr.AnyValues(kind="switch_avoided_by_other", gt_id=e.gt_id, track=e.track, old_track=e.old_track, other_gt=-1, cause=f"avoided by {', '.join(others)}", tracker=self.tracker))

    def _send_history(self, tid: int, frames: np.ndarray, rows: np.ndarray) -> None:
        """A track's whole history, one chunk, under ``track_stats/<id>`` (the inspector view names its series),
        each value kept to ``HISTORY_STEPS``."""
        if len(frames):
            rows = np.round(rows * HISTORY_STEPS) / HISTORY_STEPS
            self.cols.send(self._p(f"{TRACK_STATS}/{tid}"), rr.Scalars, frames, [rows.shape[1]] * len(frames), scalars=rows.ravel())

    def finish(self) -> None:
        """The run is complete: send what is buffered and check it was written (raises OutputError on a full disk)."""
        for open_track in self.histories.rest():
            self._send_history(*open_track)
        self.cols.flush()
        if self.options.interpolate and self._reported:
            self._log_filled()
        self.file.check_written()

    def _log_filled(self) -> None:
        """Boxes ``--interpolate`` filled into the tracks' gaps, at their frames, labelled as filled."""
        rows, filled = interpolate_rows(np.concatenate(self._reported), self.options.max_gap, self.options.interpolate)  # type: ignore[arg-type]
        rows = rows[filled]
        for frame in np.unique(rows[:, 0]).astype(int).tolist():
            r = rows[rows[:, 0] == frame]
            ids = r[:, 1].astype(np.int64)
            self._log_at(frame, L.FILLED_2D, rr.Boxes2D(
                array=r[:, 2:6], array_format=rr.Box2DFormat.XYWH, class_ids=self._class_ids(ids),
                labels=[f"#{i} filled" for i in ids.tolist()], radii=0.75))

    def _log_run_facts(self) -> None:
        self.log(L.RUN_FACTS, rr.AnyValues(tracker=self.tracker, frames_with_truth=self.analysis.frames_with_truth,
                                           first_frame=self.info.first_frame, sequence=self.info.name, fps=float(self.info.fps)), static=True)

    def _log_run_facts_early(self) -> None:
        """The lane's facts go in at its first frame (and again once ground truth first shows), updated at the end:
        a reader of a recording cut off mid-run (a killed run, a full disk) still finds its lanes and events."""
        truth = self.analysis.frames_with_truth > 0
        if self._facts_logged is None or (truth and not self._facts_logged):
            self._log_run_facts()
            self._facts_logged = truth

    def close(self, outcome: str = "done") -> None:
        with contextlib.suppress(OutputError):  # a file that can no longer be written (a full disk): its write_error says so
            for open_track in self.histories.rest():  # (a run cut short: the tracks alive at its end)
                self._send_history(*open_track)
            self.cols.flush()
        if self.file.write_error is None:  # ... and it is sent nothing more
            self._log_run_facts()  # the final count
            if self.shares and not self.file.framed and self._framing_points:  # a run shorter than the framing frames
                self.file.frame_views(np.concatenate(self._framing_points), self._pose)
            if self.lives.ids:  # static: a track's whole life reads the same at any frame
                self.log(TRACKS, rr.AnyValues(life=self.lives.documents()), static=True)
            if len(self._camera_path) > 1 and self.shares:
                self.log(L.CAMERA_PATH, rr.LineStrips3D([np.array(self._camera_path)], colors=[(255, 200, 60)], radii=0.03), static=True)
        self.file.release(outcome)
