"""The one-way pipeline: source -> detections + depth -> descriptors -> tracker step -> sinks.

Sinks get every frame with its descriptors and the tracker's record; they are closed even when
the run fails or is interrupted, so a recording always holds what was done.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from tracker.view import View

from . import interrupts
from .errors import UserError
from .camera_motion import ImageMotionEstimator
from .depth import DepthEstimate, DepthSource, MapDepth, NoDepth
from .descriptors import build_descriptors
from .events import EventDetector
from .detectors import Detector
from .lane_tracker import LaneTracker
from .replay import ResultsLane
from .sink import Sink
from .sources.frames import EVERYTHING, PICTURES, Frame, FrameNeeds, SequenceInfo, Source


#: Pipeline stages timed per run (seconds in total).
#: ``scoring`` is the lane's analysis against ground truth (``events.EventDetector``); ``sinks`` the caller's (recording, results)
STAGES = ("read", "detect", "depth", "descriptors", "motion", "track", "scoring", "sinks")
SHARED_STAGES = STAGES[:5]  #: timed once per run, whatever the number of lanes
AHEAD_STAGES = STAGES[:4]  #: the shared stages that run a frame ahead in the second thread (``FrontEnd.sense``)


@dataclass
class RunSummary:
    sequence: SequenceInfo
    tracker: str
    frames: int
    tracks: int
    completed: bool
    #: the lane's analysis against ground truth: its events, switches and fragmentations (None: not asked for)
    analysis: EventDetector | None
    timings: dict[str, float] = field(default_factory=dict)  #: seconds per stage (see STAGES), and ``waited``
    #: the shared stages ran a frame ahead in their own thread; ``waited`` is how long the lanes waited for them
    overlapped: bool = False
    detections: int = 0  #: boxes the lane was given, over all frames
    reported: int = 0  #: boxes the lane reported, over all frames
    #: of those, the boxes on one of the frame's detections (a lane whose boxes miss them is of another sequence)
    on_detections: int = 0

    @property
    def id_switches(self) -> int | None:
        """ID switches of the lane (TrackEval's IDSW), None without ground truth or without the analysis."""
        return self.analysis.id_switches if self.analysis is not None else None

    def ms_per_frame(self, stage: str) -> float:
        return 1000.0 * self.timings.get(stage, 0.0) / max(self.frames, 1)


#: a documented limit: association is quadratic in the boxes of a frame, and more than this is not a scene
MAX_DETECTIONS_PER_FRAME = 10_000


class DetectionError(UserError):
    """A frame that the detector cannot run on (the message names the frame)."""


@dataclass
class Lane:
    """One tracker and the sinks that receive its decisions; several lanes share one pass over a source.

    The tracker is ours, a peer (``peers.PeerTracker``) or a results file (``replay.ResultsLane``):
    a ``LaneTracker``, with a ``name`` and our ``step``.
    """

    tracker: LaneTracker
    sinks: Sequence[Sink] = ()
    name: str | None = None  #: what the lane is called (default: the tracker's name)


def run_tracker(
    source: Source,
    tracker: LaneTracker,
    sinks: Sequence[Sink] = (),
    depth: DepthSource | None = None,
    detector: Detector | None = None,
    progress: Callable[[Iterable[Frame]], Iterable[Frame]] | None = None,
    estimate_motion: bool = True,
    overlap: bool | None = None,
    analyse: bool = True,
) -> RunSummary:
    """Track every frame of ``source`` with one tracker; always closes the sinks."""
    return run_lanes(source, [Lane(tracker, sinks)], depth, detector, progress, estimate_motion, overlap, analyse)[0]


@dataclass
class Sensed:
    """One frame read, with its detections (the detector's, when one runs), their depth and their descriptors."""

    frame: Frame
    detections: np.ndarray
    depth: DepthEstimate
    descriptors: np.ndarray


@dataclass
class Perceived:
    """One frame as every lane is given it: detections and depth map in place, descriptors, what the camera did."""

    frame: Frame
    descriptors: np.ndarray
    view: View


class FrontEnd:
    """The part of a run that every lane shares: read, detect, depth, descriptors, image motion (each timed).

    It depends on the frames alone, never on a tracker's decisions, so it can run a frame ahead in a
    thread of its own (``run_lanes(overlap=True)``).
    """

    def __init__(self, source: Source, depth: DepthSource | None, detector: Detector | None, estimate_motion: bool,
                 progress: Callable[[Iterable[Frame]], Iterable[Frame]] | None = None, needs: FrameNeeds = EVERYTHING) -> None:
        frames = source.frames(needs)
        self.frames = iter(frames if progress is None else progress(frames))
        self.depth, self.detector = depth, detector
        self.motion = ImageMotionEstimator() if estimate_motion else None
        self.map_depth = MapDepth("gt", camera=source.info.camera)  # the frame's own depth map, when it has one
        self.image_size = (source.info.width, source.info.height) if source.info.width and source.info.height else None
        self.timings = dict.fromkeys(SHARED_STAGES, 0.0)  #: seconds per shared stage

    def sense(self) -> Sensed | None:
        """Read, detect, depth and descriptors of the next frame (None after the last): the part that can run ahead."""
        t0 = time.perf_counter()
        frame = next(self.frames, None)
        t1 = time.perf_counter()
        self.timings["read"] += t1 - t0
        return None if frame is None else self.sense_frame(frame, t1)

    def sense_frame(self, frame: Frame, started: float | None = None) -> Sensed:
        """Detect, depth and descriptors of one frame already read (``OnlineTracker`` hands its frames in here)."""
        clock, timings = time.perf_counter, self.timings
        t1 = clock() if started is None else started
        dets = frame.detections
        if self.detector is not None:
            if frame.image is not None:
                dets = self.detector.detect(frame.image)
            elif frame.warning is not None:
                dets = np.empty((0, 5))  # a gap in the footage: the tracks coast through it
            else:
                raise DetectionError(f"frame {frame.index}: no image to run the detector on")
        if len(dets) > MAX_DETECTIONS_PER_FRAME:
            raise DetectionError(f"frame {frame.index}: {len(dets):,} detections; at most {MAX_DETECTIONS_PER_FRAME:,} a frame "
                                 "are tracked (MOT20's crowds have under 300)")
        t2 = clock()
        source_depth = self.depth if self.depth is not None else (self.map_depth if frame.depth is not None else _NO_DEPTH)
        estimate = source_depth.estimate(dataclasses.replace(frame, detections=dets), dets)
        t3 = clock()
        desc = build_descriptors(dets, estimate.z_range)
        timings["detect"] += t2 - t1
        timings["depth"] += t3 - t2
        timings["descriptors"] += clock() - t3
        return Sensed(frame, dets, estimate, desc)

    def complete(self, sensed: Sensed | None) -> Perceived | None:
        """The image motion into a sensed frame (from its image when the source has none), and the view the lanes get.

        It runs in frame order in the lanes' thread: its work (optical flow) leaves Python's lock, so it overlaps detection."""
        if sensed is None:
            return None
        t4 = time.perf_counter()
        frame, dets, estimate, desc = sensed.frame, sensed.detections, sensed.depth, sensed.descriptors
        shown = dataclasses.replace(frame, detections=dets, depth=estimate.depth_map if estimate.depth_map is not None else frame.depth)
        image_motion = frame.image_motion
        if image_motion is None and self.motion is not None and frame.image is not None:
            image_motion = self.motion.estimate(frame.image, dets)
        self.timings["motion"] += time.perf_counter() - t4
        view = View(ground=estimate.ground, camera=estimate.camera, image_motion=image_motion, image_size=self.image_size)
        return Perceived(shown, desc, view)


def frame_needs(source: Source, depth: DepthSource | None, detector: Detector | None, estimate_motion: bool,
                sinks: Sequence[Sink]) -> FrameNeeds:
    """What of each frame a run reads: the pictures for a detector, for image motion the source does not give,
    for a depth model or a recording of frames; the depth maps for map depth (the default where a frame has
    one) or a recording of them. The source may leave out the rest (a sweep over public detections decodes no JPEG)."""
    # without a depth source the front end reads the frame's own map (``FrontEnd.map_depth``)
    needs = getattr(depth, "needs", EVERYTHING) if depth is not None else MapDepth.needs
    if detector is not None or (estimate_motion and not source.offers.image_motion):
        needs |= PICTURES
    for sink in sinks:
        needs |= sink.needs
    return needs


class _Ahead:
    """The front end's sensing (read, detect, depth) run one frame ahead in a second thread, so detection,
    which leaves Python's lock, overlaps the tracking and the sinks; frames still come out in order, and
    its errors are raised here."""

    def __init__(self, front: FrontEnd) -> None:
        self.front = front
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sort3d-front-end")
        self.pending: Future | None = self.pool.submit(front.sense)

    def next(self) -> Sensed | None:
        """The next frame sensed (waiting for it if need be), and the one after asked for."""
        if self.pending is None:
            return None
        sensed = self.pending.result()
        self.pending = self.pool.submit(self.front.sense) if sensed is not None else None
        return sensed

    def close(self) -> None:
        """Stop asking for frames; a frame in hand is left to finish in its thread (it is not waited for)."""
        self.pool.shutdown(wait=False, cancel_futures=True)


def run_lanes(
    source: Source,
    lanes: Sequence[Lane],
    depth: DepthSource | None = None,
    detector: Detector | None = None,
    progress: Callable[[Iterable[Frame]], Iterable[Frame]] | None = None,
    estimate_motion: bool = True,
    overlap: bool | None = None,
    analyse: bool = True,
) -> list[RunSummary]:
    """Track every frame of ``source`` with each lane's tracker on the same detections and depth.

    ``depth`` defaults to the frame's own depth map when it has one (else none); ``detector``
    replaces the source's detections by running on its frames. Frames that come without their
    image motion get it estimated from the images (``estimate_motion``). ``overlap`` reads, detects
    and measures depth a frame ahead in a second thread; the results are the same either way. By
    default it does when there are images: decoding and detecting them leave Python's lock, so the
    threads really run side by side (without images the two threads only take turns, and lose).
    ``analyse`` matches each lane's tracks to the ground truth every frame (its events and switches); a job
    whose rows TrackEval scores afterwards leaves it out. Sinks are always closed.
    """
    needs = frame_needs(source, depth, detector, estimate_motion, [s for lane in lanes for s in lane.sinks])
    front = FrontEnd(source, depth, detector, estimate_motion, progress, needs)
    overlap = (detector is not None or (source.offers.images and needs.images)) if overlap is None else overlap
    # One analysis per lane; sinks that draw it are handed it. A lane whose boxes are a file's own
    # numbers (a results lane) is matched as written. Without ``analyse`` (a sweep job: TrackEval scores
    # its rows) there is none, and a sink that draws events keeps its own.
    analyses = [EventDetector(exact_boxes=isinstance(lane.tracker, ResultsLane)) if analyse else None for lane in lanes]
    for lane, analysis in zip(lanes, analyses):
        if analysis is not None:
            for sink in lane.sinks:
                sink.start(analysis)
    frames = detections = 0
    reported = [0] * len(lanes)
    on_detections = [0] * len(lanes)
    ids: list[set[int]] = [set() for _ in lanes]
    completed = False
    outcome = "failed"
    timings = [dict.fromkeys(STAGES, 0.0) for _ in lanes]
    waited = 0.0
    clock = time.perf_counter
    ahead = None
    try:
        ahead = _Ahead(front) if overlap else None
        sense = ahead.next if ahead is not None else front.sense
        while True:
            interrupts.check()  # a Ctrl-C that came while numba compiled (or in a finaliser) ends the run here
            t0 = clock()
            sensed = sense()
            waited += clock() - t0
            item = front.complete(sensed)
            if item is None:
                break
            shown, desc, view = item.frame, item.descriptors, item.view
            for k, lane in enumerate(lanes):
                t5 = clock()
                record = lane.tracker.step(desc, frame=shown.index, view=view)
                t6 = clock()
                if analyses[k] is not None:
                    analyses[k].update(shown, desc, record)
                t7 = clock()
                for sink in lane.sinks:
                    sink.on_frame(shown, desc, record)
                timings[k]["track"] += t6 - t5
                timings[k]["scoring"] += t7 - t6
                timings[k]["sinks"] += clock() - t7
                ids[k].update(int(i) for i in record.output_ids)
                reported[k] += len(record.output_ids)
                on = record.output_det_indices
                on_detections[k] += int((on >= 0).sum()) if len(on) == len(record.output_ids) else len(record.output_ids)  # unknown: on
            frames += 1
            detections += len(desc)
        interrupts.check()
        for lane in lanes:  # what sinks still hold goes out now, while a failure can still fail the run
            for sink in lane.sinks:
                sink.finish()
        completed = True
        outcome = "done"
    except KeyboardInterrupt:
        outcome = "interrupted"
        raise
    finally:
        if ahead is not None:
            ahead.close()
        for lane in lanes:
            for sink in lane.sinks:
                sink.close(outcome)
    shared = dict(front.timings, waited=waited if overlap else 0.0)
    return [
        RunSummary(
            sequence=source.info,
            tracker=lane.name or lane.tracker.name,
            frames=frames,
            tracks=len(ids[k]),
            completed=completed,
            timings={**timings[k], **shared},
            analysis=analyses[k],
            overlapped=overlap,
            detections=detections,
            reported=reported[k],
            on_detections=on_detections[k],
        )
        for k, lane in enumerate(lanes)
    ]


_NO_DEPTH = NoDepth()
