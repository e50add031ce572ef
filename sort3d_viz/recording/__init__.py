"""Rerun recording of a tracking run: one ``.rrd`` per run, streamed to disk frame by frame.

Everything the tracker decided is logged from its ``StepRecord`` alone: detections, predictions
with their covariances, the cost matrices with the chosen assignment, births and deaths.
"""

from __future__ import annotations

import uuid
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import rerun as rr

from tracker import StepRecord

from ..camera import PinholeCamera
from ..frames import Frame, SequenceInfo
from . import layout as L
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


class RecordingSink:
    """Streams a run into ``path``; ``close`` (always called by the pipeline) finalises the file."""

    def __init__(self, path: Path, info: SequenceInfo, tracker: str, options: RecordingOptions = RecordingOptions()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.info = info
        self.tracker = tracker
        self.options = options
        self.camera = info.camera or nominal_camera(info)
        self.posed = info.camera is not None and not np.allclose(self.camera.rotation, np.eye(3))
        self.rec = rr.RecordingStream("sort3d-viz", recording_id=str(uuid.uuid4()))
        self.rec.save(self.path, default_blueprint=L.blueprint(tracker, z_up=self.posed))
        self.rec.send_recording_name(f"{info.name} / {tracker}")
        self._trail_2d: dict[int, deque] = {}
        self._trail_3d: dict[int, deque] = {}
        self._log_static()

    def _log_static(self) -> None:
        rec, cam = self.rec, self.camera
        rec.log(L.WORLD, rr.ViewCoordinates.RFU if self.posed else rr.ViewCoordinates.RDF, static=True)
        rec.log(L.CAMERA, rr.Transform3D(translation=cam.centre, mat3x3=cam.rotation.T), static=True)
        rec.log(
            L.IMAGE,
            rr.Pinhole(image_from_camera=cam.K, resolution=[cam.width, cam.height], image_plane_distance=1.5),
            static=True,
        )
        for name in L.STAT_NAMES:
            rec.log(f"{L.STATS}/{name}", rr.SeriesLines(names=name.replace("_", " ")), static=True)

    # -- per frame -------------------------------------------------------------------------
    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        rec, cam, opt = self.rec, self.camera, self.options
        rec.set_time("frame", sequence=frame.index)
        rec.set_time("time", duration=(frame.index - self.info.first_frame) / self.info.fps)
        if frame.warning:
            rec.log(L.EVENTS, rr.TextLog(f"frame {frame.index}: {frame.warning}", level="WARN"))
        if opt.log_images and frame.image is not None:
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, opt.jpeg_quality])
            if ok:
                rec.log(L.RGB, rr.EncodedImage(contents=jpg.tobytes(), media_type="image/jpeg"))
        if opt.log_depth and frame.depth is not None:
            # Full resolution so it lines up with the boxes; 16-bit millimetre PNG keeps it compact.
            mm = np.clip(np.round(np.nan_to_num(frame.depth) * 1000.0), 0, 65535).astype(np.uint16)
            ok, png = cv2.imencode(".png", mm)
            if ok:
                rec.log(L.DEPTH, rr.EncodedDepthImage(png.tobytes(), media_type="image/png", meter=1000.0, colormap="turbo"))
        self._log_detections(descriptors)
        self._log_truth(frame)
        self._log_predictions(record)
        self._log_tracks(descriptors, record)
        self._log_matches(descriptors, record)
        rec.log(L.COST_TABLE, rr.TextDocument(cost_markdown(record), media_type=rr.MediaType.MARKDOWN))
        self._log_events(record)
        stats = {
            "tracks_alive": len(record.predicted_ids) - len(record.deaths) + len(record.births),
            "detections": len(descriptors),
            "matches": len(record.matched_track_ids),
            "births": len(record.births),
            "deaths": len(record.deaths),
        }
        for name, value in stats.items():
            rec.log(f"{L.STATS}/{name}", rr.Scalars(float(value)))

    def _log_detections(self, desc: np.ndarray) -> None:
        rec = self.rec
        labels = [f"d{i} {c:.2f}" for i, c in enumerate(desc[:, 6])]
        rec.log(
            L.DETECTIONS_2D,
            rr.Boxes2D(array=desc[:, [0, 1, 3, 4]].reshape(-1, 4), array_format=rr.Box2DFormat.XYXY, colors=[(200, 200, 200)], labels=labels, show_labels=False, radii=0.75),
        )
        has_z = np.isfinite(desc[:, [2, 5]]).all(axis=1)
        centres, half = boxes_in_camera(self.camera, desc[has_z, :6])
        rec.log(L.DETECTIONS_3D, rr.Boxes3D(centers=centres, half_sizes=half, colors=[(200, 200, 200)], labels=[labels[i] for i in np.flatnonzero(has_z)], show_labels=False))

    def _log_truth(self, frame: Frame) -> None:
        if frame.truth is None:
            return
        t = frame.truth
        self.rec.log(
            L.TRUTH_2D,
            rr.Boxes2D(array=t.boxes.reshape(-1, 4), array_format=rr.Box2DFormat.XYXY, colors=[(255, 255, 255)], labels=[f"gt {int(i)} vis {v:.2f}" for i, v in zip(t.ids, t.visibility)], show_labels=False, radii=0.5),
        )

    def _log_predictions(self, record: StepRecord) -> None:
        rec, opt = self.rec, self.options
        ids = record.predicted_ids
        colours = [track_colour(i) for i in ids]
        boxes = record.predicted_boxes
        labels = [f"pred #{i}" for i in ids]
        rec.log(L.PREDICTIONS_2D, rr.Boxes2D(array=boxes[:, [0, 1, 3, 4]].reshape(-1, 4), array_format=rr.Box2DFormat.XYXY, colors=colours, labels=labels, show_labels=False, radii=0.5))
        ax = record.position_axes
        means = record.predicted_means[:, list(ax)] if len(ids) else np.empty((0, len(ax)))
        covs = record.predicted_covariances[:, list(ax)][:, :, list(ax)] if len(ids) else np.empty((0, len(ax), len(ax)))
        rec.log(L.COVARIANCE_2D, rr.Ellipses2D(centers=means[:, :2].reshape(-1, 2), half_sizes=ellipse_half_sizes(covs[:, :2, :2], opt.confidence).reshape(-1, 2), colors=colours, labels=labels, show_labels=False))
        if len(ax) == 3:
            centres, half, quats = covariance_ellipsoids(self.camera, means, covs, opt.confidence)
            rec.log(L.COVARIANCE_3D, rr.Ellipsoids3D(centers=centres, half_sizes=half, quaternions=quats, colors=colours, labels=labels, show_labels=False, fill_mode="MajorWireframe"))
            c3, h3 = boxes_in_camera(self.camera, boxes)
            rec.log(L.PREDICTIONS_3D, rr.Boxes3D(centers=c3, half_sizes=h3, colors=colours, labels=labels, show_labels=False, radii=0.005))
        else:
            rec.log(L.COVARIANCE_3D, rr.Clear(recursive=False))
            rec.log(L.PREDICTIONS_3D, rr.Clear(recursive=False))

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
        rec, cam = self.rec, self.camera
        ids = record.output_ids
        colours = [track_colour(i) for i in ids]
        labels = [f"#{i}" for i in ids]
        boxes = self._output_boxes_with_depth(desc, record)
        rec.log(L.TRACKS_2D, rr.Boxes2D(array=boxes[:, [0, 1, 3, 4]].reshape(-1, 4), array_format=rr.Box2DFormat.XYXY, colors=colours, labels=labels, class_ids=ids, radii=1.5))
        has_z = np.isfinite(boxes[:, [2, 5]]).all(axis=1)
        centres, half = boxes_in_camera(cam, boxes[has_z])
        rec.log(L.TRACKS_3D, rr.Boxes3D(centers=centres, half_sizes=half, colors=[colours[i] for i in np.flatnonzero(has_z)], labels=[labels[i] for i in np.flatnonzero(has_z)], radii=0.01))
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
        for path, trails in ((L.TRAJECTORIES_2D, self._trail_2d), (L.TRAJECTORIES_3D, self._trail_3d)):
            tids = [t for t, pts in trails.items() if len(pts) >= 2]
            strips = [np.array(trails[t]) for t in tids]
            kind = rr.LineStrips2D if path == L.TRAJECTORIES_2D else rr.LineStrips3D
            rec.log(path, kind(strips, colors=[track_colour(t) for t in tids], labels=[f"#{t}" for t in tids], show_labels=False))

    def _log_matches(self, desc: np.ndarray, record: StepRecord) -> None:
        rec = self.rec
        rows = {int(t): r for r, t in enumerate(record.predicted_ids)}
        strips_2d, strips_3d, colours, colours_3d, labels = [], [], [], [], []
        pred_centres, _ = boxes_in_camera(self.camera, record.predicted_boxes)
        det_centres, _ = boxes_in_camera(self.camera, desc[:, :6])
        for tid, di, cost, st in zip(record.matched_track_ids, record.matched_det_indices, record.matched_costs, record.matched_stage):
            r = rows[int(tid)]
            p, d = record.predicted_boxes[r], desc[di]
            strips_2d.append([[(p[0] + p[3]) / 2, (p[1] + p[4]) / 2], [(d[0] + d[3]) / 2, (d[1] + d[4]) / 2]])
            colours.append(track_colour(tid))
            labels.append(f"#{tid}->d{di} {record.stages[st].name} {cost:.2f}")
            if np.isfinite(pred_centres[r]).all() and np.isfinite(det_centres[di]).all():
                strips_3d.append([pred_centres[r], det_centres[di]])
                colours_3d.append(colours[-1])
        rec.log(L.MATCHES_2D, rr.LineStrips2D(strips_2d, colors=colours, labels=labels, show_labels=False, radii=1.0))
        rec.log(L.MATCHES_3D, rr.LineStrips3D(strips_3d, colors=colours_3d, radii=0.01))

    def _log_events(self, record: StepRecord) -> None:
        rec, f = self.rec, record.frame
        for tid, di in zip(record.births, record.birth_det_indices):
            rec.log(L.EVENTS, rr.TextLog(f"frame {f}: track #{tid} born from detection d{di}", level="DEBUG"))
        for tid in record.confirmations:
            rec.log(L.EVENTS, rr.TextLog(f"frame {f}: track #{tid} confirmed", level="INFO"))
        for d in record.deaths:
            level = "WARN" if d.reason == "max_age" else "DEBUG"
            rec.log(L.EVENTS, rr.TextLog(f"frame {f}: track #{d.track_id} deleted ({d.reason}, age {d.age}, {d.hits} hits)", level=level))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
