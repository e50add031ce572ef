"""A recording's media, logged once whatever the number of lanes: video frames (as read, or JPEG-encoded), depth
maps within their byte budget, and a moving camera's pose every frame and its path at the end."""

from __future__ import annotations

import cv2
import numpy as np
import rerun as rr

from ..sources.frames import Frame
from . import layout as L
from .depth_image import depth_millimetres
from .lane_log import LaneLog


class MediaLayer:
    """The shared media of one recording, written by the lane that holds them (``RecordingFile.add_lane``)."""

    def __init__(self, out: LaneLog) -> None:
        self.out, self.options = out, out.file.options
        self.pose: np.ndarray | None = None  #: this frame's camera-to-world pose, when the camera moves
        self._camera_path: list[np.ndarray] = []
        self._last_depth: np.ndarray | None = None
        self._depth_bytes = 0  # depth map bytes stored so far, and the size of the last one
        self._depth_last = 0
        self._frames_seen = 0

    def on_frame(self, frame: Frame, shares: bool) -> None:
        """The frame's pose (every lane needs it), and, for the lane that shares them, its image, depth and camera."""
        self.pose = frame.camera_to_world
        if not shares:
            return
        self._log_images(frame)
        T = frame.camera_to_world
        if T is not None:
            self.out.add(L.CAMERA, rr.Transform3D, 1, translation=T[None, :3, 3], mat3x3=T[None, :3, :3])
            self._camera_path.append(T[:3, 3].copy())

    def _log_images(self, frame: Frame) -> None:
        """The video frame and the depth map."""
        opt, out = self.options, self.out
        self._frames_seen += 1
        if opt.log_images and frame.image_jpeg is not None:
            out.add(L.RGB, rr.EncodedImage, 1, blob=[frame.image_jpeg], media_type=["image/jpeg"])  # as read: no re-encoding
        elif opt.log_images and frame.image is not None:
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, opt.jpeg_quality])
            if ok:
                out.add(L.RGB, rr.EncodedImage, 1, blob=[jpg.tobytes()], media_type=["image/jpeg"])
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
            out.add(L.DEPTH, rr.EncodedDepthImage, 1, blob=[png.tobytes()], media_type=["image/png"])  # millimetres, turbo: static

    def close(self) -> None:
        """Where a moving camera went, as one static line."""
        if len(self._camera_path) > 1:
            self.out.log(L.CAMERA_PATH, rr.LineStrips3D([np.array(self._camera_path)], colors=[(255, 200, 60)], radii=0.03), static=True)
