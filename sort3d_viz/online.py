"""Track from your own loop: plain boxes in, tracks out, exactly as ``sort3d-viz run`` tracks a sequence.

``OnlineTracker`` plans a run as ``run`` does (depth source, the tracker configured for it, image
motion), then runs each frame through the same front end and tracker step, and, with ``record=``,
into the same recording. Boxes may be a numpy array (``(N, 4)`` xyxy, ``(N, 5)`` + score, ``(N, 6)``
+ class id) or a ``supervision.Detections``.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tracker.boxes import IMAGE_BOX
from tracker import DEFAULT_TRACKER, StepRecord

from .camera import PinholeCamera
from .events import EventDetector
from .pipeline import FrontEnd, Lane, Sink
from .results_writer import ResultsWriter
from .recording import RecordingFile, RecordingOptions, RecordingSink
from .runner import SourcePlan, lane_tracker, plan_source
from .sources.frames import EVERYTHING, Frame, FrameNeeds, Offers, SequenceInfo
from .sources.calibration import camera_from_cam_para, camera_from_json, read_image_motion

#: ``update``'s return columns
TRACK_COLUMNS = ("x1", "y1", "x2", "y2", "track_id", "score")


@dataclass
class _Stream:
    """The source an online tracker plans against: what the caller said about the camera, frames handed in one by one."""

    info: SequenceInfo
    depth: str

    @property
    def offers(self) -> Offers:
        return Offers(detections=True, images=False, depth=self.depth, live=True)

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:
        return iter(())


def _camera(camera: PinholeCamera | str | Path | None, size: tuple[int, int]) -> PinholeCamera | None:
    """A camera as given, or read from UCMCTrack's ``cam_para.txt`` or our ``camera.json``."""
    if camera is None or isinstance(camera, PinholeCamera):
        return camera
    path = Path(camera)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such camera file (cam_para.txt or camera.json)")
    return camera_from_json(path) if path.suffix == ".json" else camera_from_cam_para(path, *size)


class OnlineTracker:
    """A tracker fed one frame of boxes at a time; ``update`` returns ``(K, 6)`` ``[x1, y1, x2, y2, track_id, score]``.

    ``tracker``: any of ``sort3d-viz run -t`` (ours, or a ``[peers]`` tracker). ``image_size`` (width,
    height) and ``fps`` are the video's. ``camera``: a ``PinholeCamera`` or a ``cam_para.txt`` /
    ``camera.json`` path (ground-plane depth is then exact). ``gmc``: a ``gmc.txt`` path or a mapping
    frame -> (2, 3) affine of the image motion; without it, motion is estimated from ``image=`` when given.
    ``depth``: as ``run --depth``; ``auto`` is ``sensor`` when the first ``update`` brings a depth map, else
    ``geometry``. ``settings``: tracker settings (``run --set``). ``record``: a ``.rrd`` to write as ``run``
    does; ``results``: a MOTChallenge results file. Call ``close()`` (or use ``with``) to complete them.

    A class column tracks each class apart (its own tracker, ids unique across classes); ground-plane
    depth assumes people's height, so other classes are better tracked with ``depth="none"``.
    """

    def __init__(self, tracker: str = DEFAULT_TRACKER, image_size: tuple[int, int] | None = None, fps: float = 30.0,
                 camera: PinholeCamera | str | Path | None = None, gmc: str | Path | Mapping[int, np.ndarray] | None = None,
                 depth: str = "auto", settings: Mapping[str, Any] | None = None, record: str | Path | None = None,
                 results: str | Path | None = None, recording_options: RecordingOptions = RecordingOptions(),
                 name: str = "online", first_frame: int = 1) -> None:
        if not (fps > 0 and np.isfinite(fps)):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        if tracker.startswith("results:"):
            raise ValueError("a results file is replayed by `sort3d-viz run`, not tracked online")
        width, height = (int(image_size[0]), int(image_size[1])) if image_size is not None else (0, 0)
        cam = _camera(camera, (width, height))
        if cam is not None and not width:
            width, height = cam.width, cam.height
        self.info = SequenceInfo(name, float(fps), width, height, 0, cam, first_frame=first_frame)
        self.tracker_name, self.depth_choice, self.settings = tracker, depth, dict(settings or {})
        if gmc is not None and not isinstance(gmc, Mapping):
            gmc = read_image_motion(Path(gmc), 10**7)
        self.gmc: Mapping[int, np.ndarray] = gmc or {}
        self.record_path = Path(record) if record is not None else None
        self.results_path = Path(results) if results is not None else None
        self.recording_options = recording_options
        self.next_frame = first_frame
        self.last_record: StepRecord | None = None  #: the tracker's record of the last frame (the first class's, with classes)
        self.records: dict[int, StepRecord] = {}  #: the last frame's record per class (class -1: boxes without a class)
        self.plan: SourcePlan | None = None
        self._front: FrontEnd | None = None
        self._lanes: dict[int, Lane] = {}
        self._analyses: dict[int, EventDetector] = {}
        self._ids: dict[tuple[int, int], int] = {}
        self._recording: RecordingFile | None = None
        self._closed = False

    # -- set-up, at the first frame (``depth="auto"`` looks at it) ------------------------------------
    def _start(self, has_depth_map: bool) -> None:
        depth = ("sensor" if has_depth_map else "geometry") if self.depth_choice == "auto" else self.depth_choice
        self.plan = plan_source(_Stream(self.info, depth), "public", depth)  # type: ignore[arg-type]
        self._front = FrontEnd(self.plan.source, self.plan.depth, None, estimate_motion=True)
        if self.record_path is not None:
            self._recording = RecordingFile(self.record_path, self.info, [self.tracker_name], self.recording_options,
                                            depth_maps=self.plan.shows_depth_maps)
            self._recording.hold()

    def _lane(self, cls: int) -> Lane:
        if cls not in self._lanes:
            if self._lanes and (self._recording is not None or self.results_path is not None):
                raise ValueError("record= and results= follow one class: pass one class's boxes (or drop the class column)")
            sinks: list[Sink] = []
            if self._recording is not None:
                sinks.append(RecordingSink(self._recording, tracker=self.tracker_name))
            if self.results_path is not None:
                sinks.append(ResultsWriter(self.results_path))
            lane = Lane(lane_tracker(self.plan, self.tracker_name, self.settings), sinks, name=self.tracker_name)  # type: ignore[arg-type]
            analysis = EventDetector()
            for sink in sinks:
                sink.start(analysis)
            self._lanes[cls], self._analyses[cls] = lane, analysis
        return self._lanes[cls]

    # -- one frame ------------------------------------------------------------------------------------
    def update(self, boxes: Any, image: np.ndarray | None = None, depth: np.ndarray | None = None,
               image_motion: np.ndarray | None = None, frame: int | None = None) -> Any:
        """Track one frame's boxes; returns the tracks reported this frame (a ``supervision.Detections`` for one).

        ``image``: the (H, W, 3) uint8 RGB frame (image motion is estimated from it, and it is recorded);
        ``depth``: an (H, W) depth map in metres; ``image_motion``: the (2, 3) affine from the previous frame.
        """
        if self._closed:
            raise RuntimeError("this OnlineTracker is closed")
        as_supervision = hasattr(boxes, "xyxy") and hasattr(boxes, "confidence")
        dets, classes = _as_detections(boxes)
        index = self.next_frame if frame is None else int(frame)
        if index < self.next_frame:
            raise ValueError(f"frame {index}: frames must come in order (the next is {self.next_frame} or later)")
        if self.plan is None:
            self._start(depth is not None)
        motion = image_motion if image_motion is not None else self.gmc.get(index)
        shown = Frame(index=index, detections=dets, image=image, depth=None if depth is None else np.asarray(depth, np.float32),
                      image_motion=motion)
        perceived = self._front.complete(self._front.sense_frame(shown))  # type: ignore[union-attr]
        assert perceived is not None
        order, present = self._classes(dets, classes)
        rows, taken = [], []
        self.records = {}
        for cls in order:
            keep = present.get(cls, np.zeros(0, int))
            lane = self._lane(cls)
            desc = perceived.descriptors[keep]
            record = lane.tracker.step(desc, frame=index, view=perceived.view)
            self._analyses[cls].update(perceived.frame, desc, record)
            for sink in lane.sinks:
                sink.on_frame(perceived.frame, desc, record)
            self.records[cls] = record
            ids = np.array([self._global_id(cls, int(i)) for i in record.output_ids], float)
            rows.append(np.column_stack([record.output_boxes[:, IMAGE_BOX], ids, record.output_scores]).reshape(-1, 6))
            det = record.output_det_indices if len(record.output_det_indices) == len(ids) else np.full(len(ids), -1)
            taken.append(np.where(det >= 0, keep[np.maximum(det, 0)] if len(keep) else -1, -1).astype(int))
        self.last_record = self.records[order[0]] if order else None
        self.next_frame = index + 1
        tracks = np.concatenate(rows) if rows else np.empty((0, 6))
        if as_supervision:
            return _to_supervision(boxes, tracks, np.concatenate(taken) if taken else np.empty(0, int))
        return tracks

    def _classes(self, dets: np.ndarray, classes: np.ndarray | None) -> tuple[list[int], dict[int, np.ndarray]]:
        """The lanes this frame steps (every class seen so far: absent ones coast) and each one's boxes."""
        if classes is None:
            if self._lanes and -1 not in self._lanes:
                if len(dets):
                    raise ValueError("boxes without a class column after boxes with one: give every frame the same columns")
                return sorted(self._lanes), {}
            present = {-1: np.arange(len(dets))}
        else:
            if -1 in self._lanes:
                raise ValueError("boxes with a class column after boxes without one: give every frame the same columns")
            present = {int(c): np.flatnonzero(classes == c) for c in np.unique(classes)}
        return sorted(set(self._lanes) | set(present)), present

    def _global_id(self, cls: int, track_id: int) -> int:
        """Ids as the tracker gives them when there is one class; unique across classes otherwise."""
        if cls == -1:
            return track_id
        return self._ids.setdefault((cls, track_id), len(self._ids) + 1)

    # -- the end --------------------------------------------------------------------------------------
    def close(self, outcome: str = "done") -> None:
        """Complete the recording and results (``outcome``: done, failed or interrupted, as a ``run`` ends)."""
        if self._closed:
            return
        self._closed = True
        try:
            if outcome == "done":
                for lane in self._lanes.values():
                    for sink in lane.sinks:
                        sink.finish()
        finally:
            for lane in self._lanes.values():
                for sink in lane.sinks:
                    sink.close(outcome)
            if self._recording is not None:
                self._recording.release(outcome)

    def __enter__(self) -> OnlineTracker:
        return self

    def __exit__(self, kind: type[BaseException] | None, *_: Any) -> None:
        self.close("done" if kind is None else "interrupted" if issubclass(kind, KeyboardInterrupt) else "failed")


def _as_detections(boxes: Any) -> tuple[np.ndarray, np.ndarray | None]:
    """``(N, 5)`` ``[x1, y1, x2, y2, score]`` and the class ids (None without a class column)."""
    if hasattr(boxes, "xyxy") and hasattr(boxes, "confidence"):  # supervision.Detections
        xyxy = np.asarray(boxes.xyxy, float).reshape(-1, 4)
        score = np.ones(len(xyxy)) if boxes.confidence is None else np.asarray(boxes.confidence, float)
        cls = None if getattr(boxes, "class_id", None) is None else np.asarray(boxes.class_id, int)
        return np.column_stack([xyxy, score]), cls
    a = np.asarray(boxes, dtype=float)
    if a.size == 0:
        return np.empty((0, 5)), (np.empty(0, int) if a.ndim == 2 and a.shape[1] == 6 else None)
    if a.ndim != 2 or a.shape[1] not in (4, 5, 6):
        raise ValueError(f"boxes must be (N, 4) xyxy, (N, 5) with a score or (N, 6) with a class; got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"box {int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])}: NaN or infinite value")
    bad = (a[:, 2] <= a[:, 0]) | (a[:, 3] <= a[:, 1])
    if bad.any():
        raise ValueError(f"box {int(np.flatnonzero(bad)[0])}: x2 <= x1 or y2 <= y1 (boxes are [x1, y1, x2, y2])")
    score = a[:, 4] if a.shape[1] >= 5 else np.ones(len(a))
    return np.column_stack([a[:, :4], score]), (a[:, 5].astype(int) if a.shape[1] == 6 else None)


def _to_supervision(detections: Any, tracks: np.ndarray, taken: np.ndarray) -> Any:
    """The input's detections that a track reported this frame, with ``tracker_id`` set (as roboflow ``trackers``
    returns them); a track reported without its detection this frame keeps its own box."""
    import supervision as sv

    ids = tracks[:, 4].astype(int)
    if (taken >= 0).all():
        out = detections[taken]
        out.tracker_id = ids
        return out
    cls = None
    if getattr(detections, "class_id", None) is not None:
        cls = np.where(taken >= 0, np.asarray(detections.class_id)[np.maximum(taken, 0)] if len(detections) else -1, -1)
    return sv.Detections(xyxy=tracks[:, :4], confidence=tracks[:, 5], class_id=cls, tracker_id=ids)
