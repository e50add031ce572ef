"""Plain footage: a video file or a folder of images, with no detections (a detector runs on it).

One unreadable frame in the middle of a video is a gap, not a failure: it is yielded without
an image and with a warning, so the run goes on and the recording shows the gap.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from .frames import EVERYTHING, Frame, FrameNeeds, Offers, SequenceInfo
from ..errors import SequenceError

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
_NO_DETECTIONS = np.empty((0, 5))


class VideoSource:
    """Frames of a video file, read with OpenCV."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            raise SequenceError(f"{self.path}: not a video OpenCV can open")
        length = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        cap.release()
        if length <= 0 or w <= 0:
            raise SequenceError(f"{self.path}: the video has no frames")
        self.info = SequenceInfo(self.path.stem, float(fps), w, h, length)

    @property
    def offers(self) -> Offers:
        return Offers(detections=False, images=True, depth="geometry")

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:  # the pictures are the source
        cap = cv2.VideoCapture(str(self.path))
        try:
            for k in range(1, self.info.length + 1):
                ok, bgr = cap.read()
                if not ok or bgr is None:
                    if k == self.info.length:
                        break  # containers often over-count the last frame
                    yield Frame(index=k, detections=_NO_DETECTIONS, warning=f"{self.path}: frame {k} unreadable, skipped")
                    continue
                yield Frame(index=k, detections=_NO_DETECTIONS, image=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        finally:
            cap.release()


class ImageFolderSource:
    """Images of a folder in name order, frame 1 first; all must share the first one's size."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.paths = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.paths:
            raise SequenceError(f"{self.folder}: no images ({', '.join(IMAGE_SUFFIXES)})")
        first = cv2.imread(str(self.paths[0]))
        if first is None:
            raise SequenceError(f"{self.paths[0]}: unreadable image (frame 1)")
        h, w = first.shape[:2]
        self.info = SequenceInfo(self.folder.name, 25.0, w, h, len(self.paths))

    @property
    def offers(self) -> Offers:
        return Offers(detections=False, images=True, depth="geometry")

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:  # the pictures are the source
        for k, path in enumerate(self.paths, 1):
            bgr = cv2.imread(str(path))
            if bgr is None:
                raise SequenceError(f"{path}: unreadable image (frame {k})")
            if bgr.shape[:2] != (self.info.height, self.info.width):
                raise SequenceError(f"{path}: image is {bgr.shape[1]}x{bgr.shape[0]}, the sequence is {self.info.width}x{self.info.height} (frame {k})")
            yield Frame(index=k, detections=_NO_DETECTIONS, image=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
