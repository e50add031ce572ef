"""Metric depth from geometry: people stand on a ground plane seen by a pinhole camera.

With a calibration (``camera.json``) the foot point's ray is intersected with the ground exactly.
Without one the plane is self-calibrated from the detections themselves: a person of height
``H_p`` whose feet are at image row ``v_f`` appears ``h = (v_f - v_h) * H_p / H_c`` pixels tall
(``v_h`` the horizon row, ``H_c`` the camera height), so a robust line fit of box height against
foot row gives the horizon and the camera height; depth is then ``f * H_c / (v_f - v_h)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np

from tracker.view import GroundPlane

from ..camera import PinholeCamera

PERSON_HEIGHT_M = 1.7
FIRST_PASSES = 5  #: reweighting passes of a fit from scratch
SETTLED_POINTS = 1000  #: from this many points on, each frame carries the last frame's fit on by one pass


@dataclass
class GroundPlaneFit:
    """Running robust fit of box height against foot row (Huber-weighted least squares)."""

    focal: float
    person_height: float = PERSON_HEIGHT_M
    max_points: int = 5000
    _rows: list[np.ndarray] = field(default_factory=list)
    slope: float = float("nan")  #: H_p / H_c
    horizon: float = float("nan")  #: v_h in pixels
    count: int = 0
    _line: tuple[float, float, float] | None = None  #: the last pass's slope, intercept and residual scale

    def add(self, boxes: np.ndarray) -> None:
        """Take this frame's confident boxes into the fit.

        Until ``SETTLED_POINTS`` points are in, each frame fits afresh (``FIRST_PASSES`` reweighting passes
        from equal weights: few points, each frame's boxes move the line). Then each frame runs one pass,
        from the weights the last frame's line and scale give its points: the iteration carries on across
        frames, as the window changes by a frame's boxes at a time, instead of starting again.
        """
        if len(boxes) == 0:
            return
        self._rows.append(np.column_stack([boxes[:, 3], boxes[:, 3] - boxes[:, 1]]))
        pts = np.concatenate(self._rows)[-self.max_points:]
        self._rows = [pts]
        self.count = len(pts)
        if len(pts) < 8 or np.ptp(pts[:, 0]) < 10:
            return
        foot, h = pts.T.copy()  # contiguous columns for the dot products below
        if self._line is None or len(pts) < SETTLED_POINTS:
            weight, passes = np.ones(len(pts)), FIRST_PASSES  # the squared Huber weights
        else:
            a, b, s = self._line
            weight, passes = _huber_weights(h - (a * foot + b), s), 1
        for _ in range(passes):  # iteratively reweighted: occluded or merged boxes are outliers
            # weighted least squares of h = a foot + b in closed form, about the weighted means
            # (lstsq's SVD gave the same slope and horizon to 1e-14 at five times the cost)
            total = weight.sum()
            foot_mean, h_mean = (weight @ foot) / total, (weight @ h) / total
            d_foot = foot - foot_mean
            weighted = weight * d_foot
            a = (weighted @ (h - h_mean)) / (weighted @ d_foot)
            b = h_mean - a * foot_mean
            r = h - (a * foot + b)
            s = 1.4826 * _median(np.abs(r)) + 1e-6
            weight = _huber_weights(r, s)
        self._line = (float(a), float(b), float(s))
        if a > 1e-3:
            self.slope, self.horizon = float(a), float(-b / a)

    @property
    def ready(self) -> bool:
        return np.isfinite(self.slope)

    @property
    def camera_height(self) -> float:
        return self.person_height / self.slope

    def depth(self, boxes: np.ndarray) -> np.ndarray:
        """Depth of each box's foot point; before the fit is ready, from box height alone."""
        if not self.ready:
            return self.focal * self.person_height / np.maximum(boxes[:, 3] - boxes[:, 1], 1.0)
        below = np.maximum(boxes[:, 3] - self.horizon, 1.0)
        return self.focal * self.camera_height / below

    def camera(self, width: int, height: int) -> PinholeCamera | None:
        """The camera this fit implies: principal point at the image centre, no roll, pitched to the horizon."""
        if not self.ready:
            return None
        pitch = math.degrees(math.atan((height / 2.0 - self.horizon) / self.focal))
        return PinholeCamera.looking_at_ground(width, height, self.focal, self.camera_height, pitch)

    def ground_plane(self, width: int, height: int) -> GroundPlane | None:
        """The ground plane of :meth:`camera`, for the tracker (None until the fit is ready)."""
        cam = self.camera(width, height)
        return None if cam is None else cam.ground_plane()

    def depth_map(self, width: int, height: int) -> np.ndarray | None:
        """Planar depth of the ground below the horizon (0 above it), for display: one column seen
        ``width`` times (a read-only view; the recording encodes it column-wise)."""
        if not self.ready:
            return None
        rows = np.arange(height, dtype=np.float32) + 0.5
        col = np.where(rows > self.horizon + 1, self.focal * self.camera_height / np.maximum(rows - self.horizon, 1e-3), 0.0)
        return np.broadcast_to(col.astype(np.float32)[:, None], (height, width))


def _huber_weights(residuals: np.ndarray, scale: float) -> np.ndarray:
    """The squared Huber weights of residuals at a robust scale (1 within 1.5 scales, falling off beyond)."""
    return np.minimum(1.0, 1.5 * scale / np.maximum(np.abs(residuals), 1e-9))


def _median(a: np.ndarray) -> float:
    """``np.median`` of a finite 1-D array by one partition (the wrapper's checks double the cost at 5,000 points)."""
    n = len(a)
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    p = np.partition(a, (k - 1, k))
    return float((p[k - 1] + p[k]) / 2)


def calibrated_foot_depth(camera: PinholeCamera, boxes: np.ndarray) -> np.ndarray:
    """Camera depth where each box's bottom-centre ray meets the ground plane z = 0 (NaN above the horizon)."""
    u = (boxes[:, 0] + boxes[:, 2]) / 2.0
    v = boxes[:, 3]
    rays = camera.pixel_rays_world(u, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -camera.centre[2] / rays[:, 2]
    return np.where((rays[:, 2] < 0) & np.isfinite(t), t, np.nan)


def calibrated_depth_map(camera: PinholeCamera) -> np.ndarray:
    """Exact depth of the ground plane for every pixel of a calibrated camera (0 above the horizon)."""
    us, vs = np.meshgrid(np.arange(camera.width) + 0.5, np.arange(camera.height) + 0.5)
    rays = camera.pixel_rays_world(us, vs)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(rays[..., 2] < 0, -camera.centre[2] / rays[..., 2], 0.0)
    return np.clip(t, 0, 200).astype(np.float32)
