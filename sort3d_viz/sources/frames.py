"""What every source yields: sequence metadata and frames of detections, images, depth, truth."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..camera import PinholeCamera


@dataclass(frozen=True)
class SequenceInfo:
    name: str
    fps: float
    width: int
    height: int
    length: int  #: number of frames (frame numbers run 1..length); 0: unknown (a live stream)
    camera: PinholeCamera | None = None
    first_frame: int = 1  #: number of the first frame (MOTChallenge 1, KITTI 0)
    #: the camera moves and each frame says where it stands (``Frame.camera_to_world``)
    camera_moves: bool = False

    def placing_camera(self) -> PinholeCamera:
        """The camera depth is placed with and drawn by: the sequence's, or the nominal one where it has no
        calibration (:meth:`PinholeCamera.nominal`), the same for the tracker and the recording."""
        return self.camera or PinholeCamera.nominal(self.width, self.height)


@dataclass(frozen=True)
class GroundTruth:
    """Annotated people in one frame; boxes are amodal ``[x1, y1, x2, y2]``."""

    ids: np.ndarray
    boxes: np.ndarray
    visibility: np.ndarray
    centres_cam: np.ndarray | None = None  #: (K, 3) metres in camera frame, when known
    #: MOT16+ ground truth: every annotated box of the frame, people or not, ``[x1, y1, x2, y2]`` ...
    annotated_boxes: np.ndarray | None = None
    #: ... and which of them are distractors (static people, reflections, ...): TrackEval drops the
    #: tracked boxes these take in its preprocessing matching before it scores
    annotated_distractor: np.ndarray | None = None


@dataclass(frozen=True)
class Frame:
    index: int  #: 1-based frame number
    detections: np.ndarray  #: (M, 5) ``[x1, y1, x2, y2, score]``
    image: np.ndarray | None = None  #: (H, W, 3) uint8 RGB
    #: the frame's JPEG file as read from disk, so a recording can store it without re-encoding
    image_jpeg: bytes | None = None
    depth: np.ndarray | None = None  #: (H, W) float32 metres, 0 = unknown
    truth: GroundTruth | None = None
    #: (M, 2) ``[z_min, z_max]`` per detection when the detections carry depth (KITTI 3D boxes)
    detection_depth: np.ndarray | None = None
    #: set when the frame could not be read and is a gap (the run goes on without it)
    warning: str | None = None
    #: (2, 3) affine carrying the previous frame's pixels into this one's, when the source knows it
    image_motion: np.ndarray | None = None
    #: (4, 4) camera-to-world pose of this frame, when the source knows it (a moving camera's ego-motion)
    camera_to_world: np.ndarray | None = None


@dataclass(frozen=True)
class FrameNeeds:
    """What of each frame a run will use, so a source may leave out what it would decode only to throw away
    (a sweep over public detections reads no JPEGs). A source may always give more than is asked."""

    images: bool = True  #: the frame's picture (a detector, a depth model, image motion from frames, a recording of frames)
    depth: bool = True  #: its depth map (sensor or ground-truth depth, a recording of depth maps)

    def __or__(self, other: FrameNeeds) -> FrameNeeds:
        return FrameNeeds(self.images or other.images, self.depth or other.depth)


EVERYTHING = FrameNeeds()
NOTHING = FrameNeeds(images=False, depth=False)
PICTURES = FrameNeeds(images=True, depth=False)
DEPTH_MAPS = FrameNeeds(images=False, depth=True)


@dataclass(frozen=True)
class Offers:
    """What a source brings to a run, so that planning never asks what class it is."""

    detections: bool  #: its own detections (public det.txt, KITTI 3D boxes, synthetic)
    images: bool  #: frames a detector can run on
    depth: str  #: the best depth it offers: ``gt``, ``sensor``, ``detections`` or ``geometry``
    truth: bool = False  #: ground truth to find events with
    results_format: str = "mot"  #: how its results are written: ``mot`` or ``kitti``
    #: a camera or stream: no known length, and stopping it (Ctrl-C) is how it ends
    live: bool = False
    #: every frame comes with its image motion (``gmc.txt``), so none is estimated from the images
    image_motion: bool = False


class Source(Protocol):
    """A sequence to track: metadata, what it offers, and a frame iterator."""

    info: SequenceInfo

    @property
    def offers(self) -> Offers: ...

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]: ...


class FrameRows:
    """Rows of a table whose column 0 is the frame, grouped by frame so each frame is a slice, not a scan."""

    def __init__(self, rows: np.ndarray) -> None:
        order = np.argsort(rows[:, 0], kind="stable")  # file order kept within a frame
        self.sorted = rows[order]
        self._frames = self.sorted[:, 0]

    def rows(self, frame: int) -> np.ndarray:
        lo, hi = np.searchsorted(self._frames, [frame, frame + 1])
        return self.sorted[lo:hi]
