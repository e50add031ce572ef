"""How the image moved between consecutive frames, from the frames themselves (BoT-SORT's GMC).

Corners of the previous frame are followed into the next with pyramidal Lucas-Kanade optical flow
and a similarity transform is fitted to them with RANSAC; corners on detected people are left out,
since people move on their own. The result is the 2x3 affine that carries the previous frame's
pixels into this frame's, what a ``gmc.txt`` file holds for sequences shipped without frames.
"""

from __future__ import annotations

import cv2
import numpy as np

IDENTITY = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: With the automatic downscale, images are shrunk by the smallest factor of at least 2 (BoT-SORT's)
#: that brings them to this width or less: 1080p is followed at 480x270, up to 960-wide video at half size.
#: 480 rather than 640 took 1080p's motion from 8.5 to 6.1 ms a frame alone (19.7 to 14.1 in a NanoDet run)
#: and erred less on the 1080p panning scene (median 1.4 px against 2.0); 768-wide PETS09 is unchanged.
WORK_WIDTH = 480


class ImageMotionEstimator:
    """Frame-to-frame image motion by sparse optical flow and RANSAC, one frame at a time.

    ``downscale`` fixes the factor the frames are shrunk by; None picks it from the image width (``WORK_WIDTH``).
    """

    def __init__(self, downscale: int | None = None, max_corners: int = 1000, min_matches: int = 12) -> None:
        self.fixed_downscale = None if downscale is None else max(1, int(downscale))
        self.downscale = self.fixed_downscale or 2  #: the factor in use (set from the first image when automatic)
        self.max_corners = max_corners
        self.min_matches = min_matches
        self._prev: np.ndarray | None = None
        self._prev_points: np.ndarray | None = None

    def _gray(self, image: np.ndarray) -> np.ndarray:
        gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
        h, w = gray.shape
        if self.fixed_downscale is None:  # the cost of finding corners grows with the pixels; the motion is global
            self.downscale = max(2, -(-w // WORK_WIDTH))
        if self.downscale > 1:
            gray = cv2.resize(gray, (w // self.downscale, h // self.downscale), interpolation=cv2.INTER_AREA)
        return gray

    def _corners(self, gray: np.ndarray, boxes: np.ndarray | None) -> np.ndarray | None:
        mask = np.full(gray.shape, 255, np.uint8)
        if boxes is not None and len(boxes):
            s = self.downscale
            for x1, y1, x2, y2 in np.asarray(boxes, float)[:, :4]:
                mask[max(0, int(y1 / s)):max(0, int(np.ceil(y2 / s))), max(0, int(x1 / s)):max(0, int(np.ceil(x2 / s)))] = 0
        return cv2.goodFeaturesToTrack(gray, maxCorners=self.max_corners, qualityLevel=0.01, minDistance=3, blockSize=3, mask=mask)

    def estimate(self, image: np.ndarray, boxes: np.ndarray | None = None) -> np.ndarray:
        """The affine from the previous frame given to this one (identity for the first, or when the flow fails)."""
        gray = self._gray(image)
        prev, prev_points = self._prev, self._prev_points
        self._prev, self._prev_points = gray, self._corners(gray, boxes)
        if prev is None or prev_points is None or len(prev_points) < self.min_matches or prev.shape != gray.shape:
            return IDENTITY.copy()
        moved, status, _ = cv2.calcOpticalFlowPyrLK(prev, gray, prev_points, None)
        ok = status.reshape(-1).astype(bool)
        if ok.sum() < self.min_matches:
            return IDENTITY.copy()
        A, inliers = cv2.estimateAffinePartial2D(prev_points[ok], moved[ok], method=cv2.RANSAC, ransacReprojThreshold=1.0)
        if A is None or inliers is None or inliers.sum() < self.min_matches:
            return IDENTITY.copy()
        A = A.astype(float)
        A[:, 2] *= self.downscale  # translation back in full-resolution pixels
        return A
