"""Live footage: a camera device (``webcam:0``) or a network stream (``rtsp://…``, anything OpenCV's
VideoCapture opens). Its length is unknown: frames come until the stream ends or the user stops."""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np

from ..errors import SequenceError
from .frames import EVERYTHING, Frame, FrameNeeds, Offers, SequenceInfo

WEBCAM_PREFIX = "webcam:"
_NO_DETECTIONS = np.empty((0, 5))


def is_stream(spec: str) -> bool:
    """``webcam:N`` or a URL (``scheme://…``)."""
    return spec.startswith(WEBCAM_PREFIX) or "://" in spec


class StreamSource:
    """Frames of a camera or a stream, opened once and read until it ends; ``info.length`` is 0 (unknown)."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        if spec.startswith(WEBCAM_PREFIX):
            index = spec[len(WEBCAM_PREFIX):]
            if not index.isdigit():
                raise SequenceError(f"{spec}: a camera is webcam:N with N its device number (webcam:0)")
            self._cap = cv2.VideoCapture(int(index))
            name = f"webcam{index}"
        else:
            self._cap = cv2.VideoCapture(spec)
            name = spec.split("://", 1)[1].strip("/").replace("/", "_").replace(":", "_") or "stream"
        if not self._cap.isOpened():
            raise SequenceError(f"{spec}: OpenCV cannot open this camera or stream")
        ok, first = self._cap.read()
        if not ok or first is None:
            self._cap.release()
            raise SequenceError(f"{spec}: opened, but no frame came")
        self._first = first
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        fps = float(fps) if fps and 0 < fps < 1000 else 25.0
        self.info = SequenceInfo(name, fps, first.shape[1], first.shape[0], 0)

    @property
    def offers(self) -> Offers:
        return Offers(detections=False, images=True, depth="geometry", live=True)

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:  # the pictures are the source
        try:
            bgr, k = self._first, 1
            while bgr is not None:
                yield Frame(index=k, detections=_NO_DETECTIONS, image=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
                ok, bgr = self._cap.read()
                bgr = bgr if ok else None
                k += 1
        finally:
            self._cap.release()
