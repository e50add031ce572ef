"""Rerun recording of a tracking run: one ``.rrd`` per run, streamed to disk frame by frame.

Everything the tracker decided is logged from its ``StepRecord`` alone: detections, predictions
with their covariances, the cost matrices with the chosen assignment, births and deaths.
"""

from __future__ import annotations

import uuid
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import rerun as rr

from tracker import StepRecord

from ..camera import PinholeCamera
from ..events import Event, EventDetector
from ..frames import Frame, SequenceInfo
from . import layout as L
from .columns import ColumnBuffer, colours_array, xyxy
from .cost_table import cost_markdown
from .geometry import boxes_in_camera, covariance_ellipsoids, ellipse_half_sizes


#: Twenty well-separated colours; consecutive ids never share one.
_PALETTE = (
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (220, 190, 255),
    (170, 110, 40), (255, 250, 200), (128, 0, 0), (170, 255, 195), (128, 128, 0), (255, 215, 180),
    (0, 0, 128), (128, 128, 128),
)


def track_colour(track_id: int) -> tuple[int, int, int]:
    """A stable colour per id: ids differing by less than 20 never share a colour."""
    return _PALETTE[int(track_id) % len(_PALETTE)]


def nominal_camera(info: SequenceInfo) -> PinholeCamera:
    """A stand-in pinhole (focal = image width) for sources without calibration, to place depth in 3D."""
    w, h = info.width or 1920, info.height or 1080
    return PinholeCamera(fx=float(w), fy=float(w), cx=w / 2.0, cy=h / 2.0, width=w, height=h)


@dataclass(frozen=True)
class RecordingOptions:
    confidence: float = 0.95  #: probability mass inside the drawn covariance ellipsoids
    trail_frames: int = 30  #: length of the trailing trajectory window
    jpeg_quality: int = 85
    log_images: bool = True
    log_depth: bool = True
    marker_frames: int = 15  #: frames an event marker stays visible while it fades
    series_batch: int = 50  #: per-frame data is sent as columns every this many frames (and at the end)


def _batching() -> rr.ChunkBatcherConfig:
    """Chunks cut by time (Rerun's 200 ms tick) rather than every 2 MB: far fewer, larger chunks.

    With the default size cut, a run of many small entities makes so many chunks that memory
    grows with the length of the run; cut by time it stays flat (benchmarks/pipeline_split.py).
    """
    config = rr.ChunkBatcherConfig.DEFAULT()
    config.flush_num_bytes = 64 * 1024 * 1024
    config.flush_num_rows = 100_000
    return config


class RecordingFile:
    """One ``.rrd`` with its default blueprint; several tracker lanes may write into it.

    The file is finalised when the last lane's sink is closed (the pipeline always closes them).
    """

    def __init__(self, path: Path, info: SequenceInfo, trackers: list[str], options: RecordingOptions = RecordingOptions()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.info, self.options, self.trackers = info, options, trackers
        self.camera = info.camera or nominal_camera(info)
        self.posed = info.camera is not None and not np.allclose(self.camera.rotation, np.eye(3))
        self.compare = len(trackers) > 1
        self.rec = rr.RecordingStream("sort3d-viz", recording_id=str(uuid.uuid4()), batcher_config=_batching())
        bp = L.comparison_blueprint(trackers, self.posed) if self.compare else L.blueprint(trackers[0], self.posed)
        self.rec.save(self.path, default_blueprint=bp)
        self.rec.send_recording_name(f"{info.name} / {' vs '.join(trackers)}")
        self._open = 0

    def sink(self, tracker: str) -> RecordingSink:
        """The sink of one tracker's lane (its own entity root when comparing)."""
        self._open += 1
        return RecordingSink(self, tracker=tracker)

    def hold(self) -> None:
        """Keep the file open past its sinks' close (to annotate it once all lanes are done)."""
        self._open += 1

    def release(self) -> None:
        self._open -= 1
        if self._open <= 0:
            self.rec.flush()
            self.rec.disconnect()


class RecordingSink:
    """Streams one tracker's decisions, and the events they cause, into a recording."""

    def __init__(self, target: Path | RecordingFile, info: SequenceInfo | None = None, tracker: str = "", options: RecordingOptions = RecordingOptions()) -> None:
        if not isinstance(target, RecordingFile):
            if info is None:
                raise ValueError("a RecordingSink on a path needs the sequence info")
            target = RecordingFile(Path(target), info, [tracker], options)
            target._open += 1
        self.file = target
        self.tracker = tracker
        self.lane = tracker if target.compare else ""
        self.rec, self.info, self.options, self.camera = target.rec, target.info, target.options, target.camera
        self.events = EventDetector()
        self._counts = dict.fromkeys(L.EVENT_COUNTERS, 0)
        self._markers: list[Event] = []
        self._trail_2d: dict[int, deque] = {}
        self._trail_3d: dict[int, deque] = {}
        self._last_depth: np.ndarray | None = None
        self._batched = 0
        self._frame = info.first_frame if info is not None else 1
        self._markers_shown = False
        self.cols = ColumnBuffer(self.rec, self.info.first_frame, self.info.fps)
        self._log_static()

    def _p(self, path: str) -> str:
        return L.lane_path(self.lane, path)

    def log(self, path: str, *args, **kwargs) -> None:
        self.rec.log(self._p(path), *args, **kwargs)

    def _log_static(self) -> None:
        cam = self.camera
        self.log(L.WORLD, rr.ViewCoordinates.RFU if self.file.posed else rr.ViewCoordinates.RDF, static=True)
        self.log(L.CAMERA, rr.Transform3D(translation=cam.centre, mat3x3=cam.rotation.T), static=True)
        self.log(L.IMAGE, rr.Pinhole(image_from_camera=cam.K, resolution=[cam.width, cam.height], image_plane_distance=1.5), static=True)
        for name in L.STAT_NAMES + L.EVENT_COUNTERS:
            self.log(f"{L.STATS}/{name}", rr.SeriesLines(names=f"{self.tracker} {name.replace('_', ' ')}" if self.lane else name.replace("_", " ")), static=True)
        # Styling that never changes is static; the per-frame data goes out as columns.
        styles = {
            L.DETECTIONS_2D: rr.Boxes2D.from_fields(radii=0.75, show_labels=False),
            L.TRUTH_2D: rr.Boxes2D.from_fields(radii=0.5, show_labels=False),
            L.PREDICTIONS_2D: rr.Boxes2D.from_fields(radii=0.5, show_labels=False),
            L.TRACKS_2D: rr.Boxes2D.from_fields(radii=1.5),
            L.COVARIANCE_2D: rr.Ellipses2D.from_fields(show_labels=False),
            L.DETECTIONS_3D: rr.Boxes3D.from_fields(show_labels=False),
            L.TRUTH_3D: rr.Boxes3D.from_fields(radii=0.004, show_labels=False),
            L.PREDICTIONS_3D: rr.Boxes3D.from_fields(radii=0.005, show_labels=False),
            L.TRACKS_3D: rr.Boxes3D.from_fields(radii=0.01),
            L.COVARIANCE_3D: rr.Ellipsoids3D.from_fields(show_labels=False, fill_mode="MajorWireframe"),
            L.TRAJECTORIES_2D: rr.LineStrips2D.from_fields(show_labels=False),
            L.TRAJECTORIES_3D: rr.LineStrips3D.from_fields(show_labels=False),
            L.MATCHES_2D: rr.LineStrips2D.from_fields(radii=1.0, show_labels=False),
            L.MATCHES_3D: rr.LineStrips3D.from_fields(radii=0.01),
            L.MARKERS_2D: rr.Points2D.from_fields(radii=8.0),
            L.MARKERS_3D: rr.Points3D.from_fields(radii=0.12),
        }
        for path, style in styles.items():
            self.log(path, style, static=True)

    # -- per frame -------------------------------------------------------------------------
    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        rec, opt = self.rec, self.options
        self._frame = frame.index
        rec.set_time("frame", sequence=frame.index)
        rec.set_time("time", duration=(frame.index - self.info.first_frame) / self.info.fps)
        if frame.warning:
            self.log(L.EVENTS, rr.TextLog(f"frame {frame.index}: {frame.warning}", level="WARN"))
        if opt.log_images and frame.image_jpeg is not None:
            self._add(L.RGB, rr.EncodedImage, 1, blob=[frame.image_jpeg], media_type=["image/jpeg"])  # as read: no re-encoding
        elif opt.log_images and frame.image is not None:
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, opt.jpeg_quality])
            if ok:
                self._add(L.RGB, rr.EncodedImage, 1, blob=[jpg.tobytes()], media_type=["image/jpeg"])
        if opt.log_depth and frame.depth is not None and frame.depth is not self._last_depth:
            self._last_depth = frame.depth  # a map that did not change (geometry) is stored once
            # Full resolution so it lines up with the boxes; 16-bit millimetre PNG keeps it compact.
            mm = np.clip(np.round(np.nan_to_num(frame.depth) * 1000.0), 0, 65535).astype(np.uint16)
            ok, png = cv2.imencode(".png", mm)
            if ok:
                self.log(L.DEPTH, rr.EncodedDepthImage(png.tobytes(), media_type="image/png", meter=1000.0, colormap="turbo"))
        self._log_detections(descriptors)
        self._log_truth(frame)
        self._log_predictions(record)
        self._log_tracks(descriptors, record)
        self._log_matches(descriptors, record)
        self._add(L.COST_TABLE, rr.TextDocument, 1, text=[cost_markdown(record)], media_type=["text/markdown"])
        self._log_lifecycle(record)
        self._log_events(frame, descriptors, record)
        stats = {
            "tracks_alive": len(record.predicted_ids) - len(record.deaths) + len(record.births),
            "detections": len(descriptors),
            "matches": len(record.matched_track_ids),
            "births": len(record.births),
            "deaths": len(record.deaths),
        }
        for name, value in stats.items():
            self._add(f"{L.STATS}/{name}", rr.Scalars, 1, scalars=np.array([float(value)]))
        self._batched += 1
        if self._batched >= self.options.series_batch:
            self.cols.flush()
            self._batched = 0

    def _add(self, path: str, archetype: Any, n: int, **components: Any) -> None:
        self.cols.add(self._frame, self._p(path), archetype, n, **components)

    def _log_detections(self, desc: np.ndarray) -> None:
        labels = [f"d{i} {c:.2f}" for i, c in enumerate(desc[:, 6])]
        centres, half = xyxy(desc[:, [0, 1, 3, 4]])
        grey = colours_array([(200, 200, 200)] * len(desc))
        self._add(L.DETECTIONS_2D, rr.Boxes2D, len(desc), centers=centres, half_sizes=half, colors=grey, labels=labels)
        has_z = np.isfinite(desc[:, [2, 5]]).all(axis=1)
        c3, h3 = boxes_in_camera(self.camera, desc[has_z, :6])
        self._add(L.DETECTIONS_3D, rr.Boxes3D, int(has_z.sum()), centers=c3, half_sizes=h3, colors=grey[has_z], labels=[labels[i] for i in np.flatnonzero(has_z)])

    def _log_truth(self, frame: Frame) -> None:
        if frame.truth is None:
            return
        t = frame.truth
        centres, half = xyxy(t.boxes)
        labels = [f"gt {int(i)} vis {v:.2f}" for i, v in zip(t.ids, t.visibility)]
        white = colours_array([(255, 255, 255)] * len(t.ids))
        self._add(L.TRUTH_2D, rr.Boxes2D, len(t.ids), centers=centres, half_sizes=half, colors=white, labels=labels)
        if t.centres_cam is not None and len(t.centres_cam) == len(t.ids):
            # Ground truth in 3D: the annotated box back-projected at the person's true depth.
            z = t.centres_cam[:, 2]
            boxes = np.column_stack([t.boxes[:, 0], t.boxes[:, 1], z - 0.25, t.boxes[:, 2], t.boxes[:, 3], z + 0.25])
            c3, h3 = boxes_in_camera(self.camera, boxes)
            self._add(L.TRUTH_3D, rr.Boxes3D, len(t.ids), centers=c3, half_sizes=h3, colors=white, labels=labels)

    def _log_predictions(self, record: StepRecord) -> None:
        opt = self.options
        ids = record.predicted_ids
        n = len(ids)
        colours = colours_array([track_colour(i) for i in ids])
        boxes = record.predicted_boxes
        labels = [f"pred #{i}" for i in ids]
        centres, half = xyxy(boxes[:, [0, 1, 3, 4]])
        self._add(L.PREDICTIONS_2D, rr.Boxes2D, n, centers=centres, half_sizes=half, colors=colours, labels=labels)
        ax = list(record.position_axes)
        means = record.predicted_means[:, ax] if n else np.empty((0, len(ax)))
        covs = record.predicted_covariances[:, ax][:, :, ax] if n else np.empty((0, len(ax), len(ax)))
        self._add(L.COVARIANCE_2D, rr.Ellipses2D, n, centers=means[:, :2].reshape(-1, 2), half_sizes=ellipse_half_sizes(covs[:, :2, :2], opt.confidence).reshape(-1, 2), colors=colours, labels=labels)
        if len(ax) == 3:
            c, h, q = covariance_ellipsoids(self.camera, means, covs, opt.confidence)
            self._add(L.COVARIANCE_3D, rr.Ellipsoids3D, n, centers=c, half_sizes=h, quaternions=q, colors=colours, labels=labels)
            c3, h3 = boxes_in_camera(self.camera, boxes)
            self._add(L.PREDICTIONS_3D, rr.Boxes3D, n, centers=c3, half_sizes=h3, colors=colours, labels=labels)

    def _output_boxes_with_depth(self, desc: np.ndarray, record: StepRecord) -> np.ndarray:
        """Reported boxes; trackers without depth borrow the depth range of the matched detection."""
        boxes = record.output_boxes.copy()
        missing = ~np.isfinite(boxes[:, [2, 5]]).all(axis=1)
        if missing.any():
            det_of = dict(zip(record.matched_track_ids.tolist(), record.matched_det_indices.tolist()))
            for r in np.flatnonzero(missing):
                d = det_of.get(int(record.output_ids[r]))
                if d is not None:
                    boxes[r, [2, 5]] = desc[d, [2, 5]]
        return boxes

    def _log_tracks(self, desc: np.ndarray, record: StepRecord) -> None:
        cam = self.camera
        ids = record.output_ids
        colours = colours_array([track_colour(i) for i in ids])
        labels = [f"#{i}" for i in ids]
        boxes = self._output_boxes_with_depth(desc, record)
        centres2, half2 = xyxy(boxes[:, [0, 1, 3, 4]])
        self._add(L.TRACKS_2D, rr.Boxes2D, len(ids), centers=centres2, half_sizes=half2, colors=colours, labels=labels, class_ids=ids.astype(np.uint16))
        has_z = np.isfinite(boxes[:, [2, 5]]).all(axis=1)
        centres, half = boxes_in_camera(cam, boxes[has_z])
        self._add(L.TRACKS_3D, rr.Boxes3D, int(has_z.sum()), centers=centres, half_sizes=half, colors=colours[has_z], labels=[labels[i] for i in np.flatnonzero(has_z)])
        # Trailing trajectories of the tracks alive; a dead track's trail goes with it.
        alive = set(int(i) for i in record.predicted_ids) | set(int(i) for i in record.births)
        alive -= set(int(i) for i in record.death_ids)
        for trails in (self._trail_2d, self._trail_3d):
            for tid in list(trails):
                if tid not in alive:
                    del trails[tid]
        feet = np.stack([(boxes[:, 0] + boxes[:, 3]) / 2, boxes[:, 4]], axis=1)
        for k, tid in enumerate(ids.tolist()):
            self._trail_2d.setdefault(tid, deque(maxlen=self.options.trail_frames)).append(feet[k])
        for centre, tid in zip(centres, ids[has_z].tolist()):
            self._trail_3d.setdefault(tid, deque(maxlen=self.options.trail_frames)).append(centre)
        for path, trails, kind in ((L.TRAJECTORIES_2D, self._trail_2d, rr.LineStrips2D), (L.TRAJECTORIES_3D, self._trail_3d, rr.LineStrips3D)):
            tids = [t for t, pts in trails.items() if len(pts) >= 2]
            self._add(path, kind, len(tids), strips=[np.array(trails[t]) for t in tids], colors=colours_array([track_colour(t) for t in tids]), labels=[f"#{t}" for t in tids])

    def _log_matches(self, desc: np.ndarray, record: StepRecord) -> None:
        rows = {int(t): r for r, t in enumerate(record.predicted_ids)}
        strips_2d, strips_3d, colours, colours_3d, labels = [], [], [], [], []
        pred_centres, _ = boxes_in_camera(self.camera, record.predicted_boxes)
        det_centres, _ = boxes_in_camera(self.camera, desc[:, :6])
        for tid, di, cost, st in zip(record.matched_track_ids, record.matched_det_indices, record.matched_costs, record.matched_stage):
            r = rows[int(tid)]
            p, d = record.predicted_boxes[r], desc[di]
            strips_2d.append(np.array([[(p[0] + p[3]) / 2, (p[1] + p[4]) / 2], [(d[0] + d[3]) / 2, (d[1] + d[4]) / 2]]))
            colours.append(track_colour(tid))
            labels.append(f"#{tid}->d{di} {record.stages[st].name} {cost:.2f}")
            if np.isfinite(pred_centres[r]).all() and np.isfinite(det_centres[di]).all():
                strips_3d.append(np.array([pred_centres[r], det_centres[di]]))
                colours_3d.append(colours[-1])
        self._add(L.MATCHES_2D, rr.LineStrips2D, len(strips_2d), strips=strips_2d, colors=colours_array(colours), labels=labels)
        self._add(L.MATCHES_3D, rr.LineStrips3D, len(strips_3d), strips=strips_3d, colors=colours_array(colours_3d))

    def _log_lifecycle(self, record: StepRecord) -> None:
        f = record.frame
        for tid, di in zip(record.births, record.birth_det_indices):
            self.log(L.LIFECYCLE, rr.TextLog(f"frame {f}: track #{tid} born from detection d{di}", level="DEBUG"))
        for tid in record.confirmations:
            self.log(L.LIFECYCLE, rr.TextLog(f"frame {f}: track #{tid} confirmed", level="INFO"))
        for d in record.deaths:
            level = "WARN" if d.reason == "max_age" else "DEBUG"
            self.log(L.LIFECYCLE, rr.TextLog(f"frame {f}: track #{d.track_id} deleted ({d.reason}, age {d.age}, {d.hits} hits)", level=level))

    def _log_events(self, frame: Frame, desc: np.ndarray, record: StepRecord) -> None:
        """Events against ground truth: WARN lines, structured rows, fading markers and counters."""
        new = self.events.update(frame, desc, record)
        for e in new:
            self.log(L.EVENTS, rr.TextLog(e.line(), level="WARN"))
            self.log(L.EVENT_LIST, rr.AnyValues(kind=e.kind, gt_id=e.gt_id, track=e.track, old_track=e.old_track, other_gt=e.other_gt, cause=e.cause, tracker=self.tracker))
            if e.kind in self._counts:
                self._counts[e.kind] += 1
        if frame.truth is not None:
            for name, n in self._counts.items():
                self._add(f"{L.STATS}/{name}", rr.Scalars, 1, scalars=np.array([float(n)]))
        # Markers fade out over a few frames so a user stepping through sees where it happened.
        fade = self.options.marker_frames
        self._markers = [e for e in self._markers if frame.index - e.frame < fade] + [e for e in new if e.kind != "fragmentation"]
        if self._markers or self._markers_shown:  # once they are gone, one empty row clears them
            self._markers_shown = bool(self._markers)
            alpha = [int(255 * (1 - (frame.index - e.frame) / fade)) for e in self._markers]
            colour = {"id_switch": (255, 40, 40), "lost": (255, 160, 0), "recovered": (60, 220, 90), "occlusion": (120, 160, 255)}
            colours = np.array([(*colour.get(e.kind, (255, 255, 255)), a) for e, a in zip(self._markers, alpha)], np.uint8).reshape(-1, 4)
            labels = [e.kind.replace("_", " ") + (f" gt {e.gt_id}") for e in self._markers]
            pts = np.array([[e.u, e.v] for e in self._markers]).reshape(-1, 2)
            self._add(L.MARKERS_2D, rr.Points2D, len(pts), positions=pts, colors=colours, labels=labels)
            with_depth = np.array([np.isfinite(e.depth) for e in self._markers], bool)
            m = [e for e, ok in zip(self._markers, with_depth) if ok]
            p3 = self.camera.backproject(np.array([e.u for e in m]), np.array([e.v for e in m]), np.array([e.depth for e in m])).reshape(-1, 3)
            self._add(L.MARKERS_3D, rr.Points3D, len(m), positions=p3, colors=colours[with_depth] if len(m) else colours[:0], labels=[lab for lab, ok in zip(labels, with_depth) if ok])

    def mark_avoided(self, switches: list[tuple[Event, list[str]]]) -> None:
        """Mark this lane's ID switches that other trackers avoided, at the frames they happened."""
        self.cols.flush()
        for e, others in switches:
            self.rec.set_time("frame", sequence=e.frame)
            self.rec.set_time("time", duration=(e.frame - self.info.first_frame) / self.info.fps)
            text = f"frame {e.frame}: ID switch of gt {e.gt_id} (#{e.old_track} -> #{e.track}) that {', '.join(others)} avoided"
            self.log(L.EVENTS, rr.TextLog(text, level="WARN"))
            self.log(L.EVENT_COMPARE, rr.AnyValues(kind="switch_avoided_by_other", gt_id=e.gt_id, track=e.track, old_track=e.old_track, other_gt=-1, cause=f"avoided by {', '.join(others)}", tracker=self.tracker))

    def close(self) -> None:
        self.cols.flush()
        self.file.release()
