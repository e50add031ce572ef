"""The one-way pipeline: source -> detections + depth -> descriptors -> tracker step -> sinks.

Sinks get every frame with its descriptors and the tracker's record; they are closed even when
the run fails or is interrupted, so a recording always holds what was done.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from tracker import StepRecord, Tracker
from tracker.view import View

from .camera_motion import ImageMotionEstimator
from .depth import DepthSource, MapDepth, NoDepth
from .descriptors import build_descriptors
from .events import EventDetector
from .detectors import Detector
from .camera import PinholeCamera
from .sources.frames import Frame, SequenceInfo, Source
from .sources.kitti import kitti_result_rows
from .sources.motchallenge import result_rows
from .outputs import OutputError, StagedFile


class Sink(Protocol):
    """Receives each frame after tracking."""

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None: ...
    def close(self, outcome: str = "done") -> None:
        """The run ended: ``done``, ``failed`` or ``interrupted`` (see ``outputs.OUTCOMES``).

        A sink that draws the lane's analysis also has ``start(analysis)``, called before the first frame,
        and one that buffers has ``finish()``, called after the last frame of a complete run (it may raise).
        """


@dataclass
class ResultsWriter:
    """Result rows, one file per run, written as frames arrive: MOTChallenge (``mot``) or KITTI (``kitti``).

    Rows go to a file of their own beside ``path``, renamed over it when the run completes (see
    ``outputs.StagedFile``), so a failed run never leaves a half-written results file at ``path``.
    """

    path: Path
    fmt: str = "mot"
    camera: PinholeCamera | None = None  #: with KITTI rows: back-project each track's feet into 3D

    def __post_init__(self) -> None:
        self.staged = StagedFile(Path(self.path))  # raises OutputError when it cannot be written
        # Unbuffered, one write per frame: a run killed at any moment leaves whole rows only.
        self._fh = open(self.staged.temp, "wb", buffering=0)
        self._size = 0
        self.write_error: str | None = None

    def _write(self, text: str) -> None:
        data = text.encode("utf-8")
        try:
            written = self._fh.write(data)
            if written != len(data):  # the disk filled mid-frame: take the half frame back
                raise OSError(28, "No space left on device")
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fh.fileno(), self._size)
            self.write_error = exc.strerror or str(exc)
            raise OutputError(f"{self.path}: cannot be written ({self.write_error})") from None
        self._size += len(data)

    def on_frame(self, frame: Frame, descriptors: np.ndarray, record: StepRecord) -> None:
        boxes = record.output_boxes[:, [0, 1, 3, 4]]
        if self.fmt == "kitti":
            rows = kitti_result_rows(frame.index, record.output_ids, boxes, record.output_scores, self._feet(descriptors, record))
        else:
            rows = result_rows(frame.index, record.output_ids, boxes, record.output_scores)
        if rows:
            self._write("\n".join(rows) + "\n")

    def _feet(self, desc: np.ndarray, record: StepRecord) -> np.ndarray | None:
        """Bottom-centre of each reported box in camera metres: the track's own position where the
        tracker located it in metres, else the box's bottom at the track's (or its detection's) depth."""
        if self.camera is None:
            return None
        b = record.output_boxes
        z = (b[:, 2] + b[:, 5]) / 2.0
        det = record.output_det_indices if len(record.output_det_indices) == len(b) else np.full(len(b), -1)
        borrow = ~np.isfinite(z) & (det >= 0)
        z[borrow] = (desc[det[borrow], 2] + desc[det[borrow], 5]) / 2.0
        feet = self.camera.backproject((b[:, 0] + b[:, 3]) / 2.0, b[:, 4], z)
        if record.output_points is not None:
            own = np.isfinite(record.output_points).all(axis=1)
            p = record.output_points[own]
            # x and depth from the track; the bottom of the box at that depth for the height
            feet[own] = np.column_stack([p[:, 0], (b[own, 4] - self.camera.cy) * p[:, 2] / self.camera.fy, p[:, 2]])
        return feet

    def close(self, outcome: str = "done") -> None:
        if not self._fh.closed:
            with contextlib.suppress(OSError):
                self._fh.close()
            self.staged.finish("failed" if self.write_error is not None else outcome)


#: Pipeline stages timed per run (seconds in total).
#: ``scoring`` is the lane's analysis against ground truth (``events.EventDetector``); ``sinks`` the caller's (recording, results)
STAGES = ("read", "detect", "depth", "descriptors", "motion", "track", "scoring", "sinks")


@dataclass
class RunSummary:
    sequence: SequenceInfo
    tracker: str
    frames: int
    tracks: int
    completed: bool
    #: the lane's analysis against ground truth: its events, switches and fragmentations
    analysis: EventDetector
    timings: dict[str, float] = field(default_factory=dict)  #: seconds per stage (see STAGES)

    @property
    def id_switches(self) -> int | None:
        """ID switches of the lane (TrackEval's IDSW), None without ground truth."""
        return self.analysis.id_switches

    def ms_per_frame(self, stage: str) -> float:
        return 1000.0 * self.timings.get(stage, 0.0) / max(self.frames, 1)


class DetectionError(ValueError):
    """A frame that the detector cannot run on (the message names the frame)."""


@dataclass
class Lane:
    """One tracker and the sinks that receive its decisions; several lanes share one pass over a source.

    The tracker is ours, a peer (``peers.PeerTracker``) or a results file (``replay.ResultsLane``):
    anything with a ``name`` and our ``step``.
    """

    tracker: Tracker
    sinks: Sequence[Sink] = ()
    name: str | None = None  #: what the lane is called (default: the tracker's name)


def run_tracker(
    source: Source,
    tracker: Tracker,
    sinks: Sequence[Sink] = (),
    depth: DepthSource | None = None,
    detector: Detector | None = None,
    progress: Callable[[Iterable[Frame]], Iterable[Frame]] | None = None,
    estimate_motion: bool = True,
) -> RunSummary:
    """Track every frame of ``source`` with one tracker; always closes the sinks."""
    return run_lanes(source, [Lane(tracker, sinks)], depth, detector, progress, estimate_motion)[0]


def run_lanes(
    source: Source,
    lanes: Sequence[Lane],
    depth: DepthSource | None = None,
    detector: Detector | None = None,
    progress: Callable[[Iterable[Frame]], Iterable[Frame]] | None = None,
    estimate_motion: bool = True,
) -> list[RunSummary]:
    """Track every frame of ``source`` with each lane's tracker on the same detections and depth.

    ``depth`` defaults to the frame's own depth map when it has one (else none); ``detector``
    replaces the source's detections by running on its frames. Frames that come without their
    image motion get it estimated from the images (``estimate_motion``). Sinks are always closed.
    """
    motion = ImageMotionEstimator() if estimate_motion else None
    map_depth = MapDepth("gt", camera=source.info.camera)  # the frame's own depth map, when it has one
    # One analysis per lane; sinks that draw it are handed it. A lane whose boxes are a file's own
    # numbers (a results lane says so with ``reports_file_boxes``) is matched as written.
    analyses = [EventDetector(exact_boxes=getattr(lane.tracker, "reports_file_boxes", False)) for lane in lanes]
    for lane, analysis in zip(lanes, analyses):
        for sink in lane.sinks:
            if hasattr(sink, "start"):
                sink.start(analysis)
    frames = 0
    ids: list[set[int]] = [set() for _ in lanes]
    completed = False
    outcome = "failed"
    timings = [dict.fromkeys(STAGES, 0.0) for _ in lanes]
    shared = dict.fromkeys(STAGES[:5], 0.0)
    iterator: Iterable[Frame] = source.frames()
    if progress is not None:
        iterator = progress(iterator)
    clock = time.perf_counter
    image_size = (source.info.width, source.info.height) if source.info.width and source.info.height else None
    try:
        it = iter(iterator)
        while True:
            t0 = clock()
            frame = next(it, None)
            t1 = clock()
            shared["read"] += t1 - t0
            if frame is None:
                break
            dets = frame.detections
            if detector is not None:
                if frame.image is not None:
                    dets = detector.detect(frame.image)
                elif frame.warning is not None:
                    dets = np.empty((0, 5))  # a gap in the footage: the tracks coast through it
                else:
                    raise DetectionError(f"frame {frame.index}: no image to run the detector on")
            t2 = clock()
            source_depth = depth if depth is not None else (map_depth if frame.depth is not None else _NO_DEPTH)
            estimate = source_depth.estimate(dataclasses.replace(frame, detections=dets), dets)
            t3 = clock()
            desc = build_descriptors(dets, estimate.z_range)
            t4 = clock()
            shared["detect"] += t2 - t1
            shared["depth"] += t3 - t2
            shared["descriptors"] += t4 - t3
            shown = dataclasses.replace(frame, detections=dets, depth=estimate.depth_map if estimate.depth_map is not None else frame.depth)
            image_motion = frame.image_motion
            if image_motion is None and motion is not None and frame.image is not None:
                image_motion = motion.estimate(frame.image, dets)
            shared["motion"] += clock() - t4
            view = View(ground=estimate.ground, camera=estimate.camera, image_motion=image_motion, image_size=image_size)
            for k, lane in enumerate(lanes):
                t5 = clock()
                record = lane.tracker.step(desc, frame=frame.index, view=view)
                t6 = clock()
                analyses[k].update(shown, desc, record)
                t7 = clock()
                for sink in lane.sinks:
                    sink.on_frame(shown, desc, record)
                timings[k]["track"] += t6 - t5
                timings[k]["scoring"] += t7 - t6
                timings[k]["sinks"] += clock() - t7
                ids[k].update(int(i) for i in record.output_ids)
            frames += 1
        for lane in lanes:  # what sinks still hold goes out now, while a failure can still fail the run
            for sink in lane.sinks:
                finish = getattr(sink, "finish", None)
                if finish is not None:
                    finish()
        completed = True
        outcome = "done"
    except KeyboardInterrupt:
        outcome = "interrupted"
        raise
    finally:
        for lane in lanes:
            for sink in lane.sinks:
                sink.close(outcome)
    return [
        RunSummary(
            sequence=source.info,
            tracker=lane.name or lane.tracker.name,
            frames=frames,
            tracks=len(ids[k]),
            completed=completed,
            timings={**timings[k], **shared},
            analysis=analyses[k],
        )
        for k, lane in enumerate(lanes)
    ]


_NO_DEPTH = NoDepth()
