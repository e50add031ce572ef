"""Where the depth tracker puts people in metres, and how that follows the camera.

On the ground plane ``[x, y]`` (the feet through the frame's ground homography, as UCMCTrack) or in 3D
``[x, y, z]`` (the box centre at its measured depth, in a world frame when the camera pose is known). A
detection's pixel noise is carried into metres through the projection's Jacobian, so a far person is
uncertain along the viewing ray and a near one is not. Camera motion moves the image part by the frame's
image motion (GMC), ground positions through the homography, and 3D positions stay in the world while
the image box follows their projection.
"""

from __future__ import annotations

import math

import numpy as np

from . import costs, ground_warp
from .depth_config import DepthConfig
from .view import CameraPose, View

#: metric variance of a track that has not been located in metres yet
UNKNOWN_VAR = 1e8
#: the camera assumed when descriptors carry depth but the frame's view has no calibrated camera:
#: a 1000-pixel focal length, so positions are roughly metres and depth is exactly the descriptors'
NOMINAL_CAMERA = CameraPose(np.array([[1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0], [0.0, 0.0, 1.0]]))
#: a box whose bottom lies this close to the image's bottom edge (a fraction of the image height) is cut off there
BORDER_FRACTION = 0.005


def located(P: np.ndarray) -> np.ndarray:
    """Which tracks have been placed in metres (a track born without a position keeps a huge variance)."""
    return P[:, 4, 4] < UNKNOWN_VAR / 10


class MetricPlacement:
    """The metric part of a state laid out ``[u, v, w, h, metric..., velocities...]``: measuring, moving, drawing."""

    def __init__(self, config: DepthConfig, metric_dim: int, dim_z: int, dim_x: int) -> None:
        self.config, self.k, self.dim_z, self.dim_x = config, metric_dim, dim_z, dim_x
        self.m = slice(4, 4 + metric_dim)  #: metric block of the measurement (and of the state)
        self.vm = slice(dim_z + 4, dim_z + 4 + metric_dim)  #: its velocities

    # -- measuring -------------------------------------------------------------------------
    def _det_depth(self, dets: np.ndarray) -> np.ndarray:
        w = self.config.depth_reference
        return (1.0 - w) * dets[:, 2] + w * dets[:, 5]

    def _det_depth_var(self, dets: np.ndarray) -> np.ndarray:
        """The depth source's noise plus the spread seen inside the box (a partly hidden person mixes in the occluder)."""
        c = self.config
        d = self._det_depth(dets)
        spread = (dets[:, 5] - dets[:, 2]) / 2.0
        return (c.depth_noise_relative * np.abs(d) + c.depth_noise_absolute) ** 2 + c.depth_spread_weight * spread**2

    def locate(self, dets: np.ndarray, u: np.ndarray, h: np.ndarray, view: View) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Metric positions ``(M, k)`` and covariances of detections in this view (None: it cannot tell)."""
        c = self.config
        var_px = (c.foot_noise * h) ** 2
        if c.position == "ground":
            if view.ground is None:
                return None, None
            cov = np.zeros((len(u), 2, 2))
            cov[:, 0, 0] = cov[:, 1, 1] = var_px
            pos, cov, _ = view.ground.locate(u, dets[:, 4], cov)
            if view.image_size is not None:
                # A box cut off by the image's bottom edge does not show where the feet are.
                height = view.image_size[1]
                cut = np.abs(dets[:, 4] - height) <= BORDER_FRACTION * height
                pos[cut] = np.nan
            return pos, cov
        v = (dets[:, 1] + dets[:, 4]) / 2.0
        pos, cov, _ = (view.camera or NOMINAL_CAMERA).locate(u, v, self._det_depth(dets), var_px, var_px, self._det_depth_var(dets))
        return pos, cov

    # -- following the camera --------------------------------------------------------------
    def compensate(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
        """Carry predictions along with the camera: the image motion (GMC) and, in 3D, the camera pose."""
        k = self.k
        if view.image_motion is not None and len(x):
            A, t = view.image_motion[:, :2], view.image_motion[:, 2]
            scale = math.sqrt(abs(np.linalg.det(A)))
            T = np.eye(self.dim_x)
            for base in (0, self.dim_z):  # centre and its velocity turn with the image; sizes scale
                T[base:base + 2, base:base + 2] = A
                T[base + 2, base + 2] = T[base + 3, base + 3] = scale
            x = x @ T.T
            x[:, :2] += t
            P = T @ P @ T.T
            if k and self.config.position == "ground" and view.ground is not None:
                x, P = self._warp_ground(x, P, view, A, t)
        if k and self.config.position == "camera" and view.camera is not None and len(x):
            # The image box goes where its 3D position projects: the camera may have moved.
            known = np.flatnonzero(located(P))
            if len(known):
                uv, depth = view.camera.project(x[known][:, self.m])
                ok = np.isfinite(uv).all(axis=1) & (depth > 0)
                rows = known[ok]
                x = x.copy()
                x[rows, 0:2] = uv[ok]
                x[rows, self.dim_z:self.dim_z + 2] = 0.0
        return x, P

    def _warp_ground(self, x: np.ndarray, P: np.ndarray, view: View, A: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Move ground positions by the image motion (project the feet, warp, locate again), as UCMCTrack does."""
        known = np.flatnonzero(located(P))
        if len(known) == 0:
            return x, P
        return ground_warp.warp_ground(x, P, known, view.ground, A, t, self.m.start, self.vm.start)

    # -- for depth order and the debugger --------------------------------------------------
    def camera_depth(self, x: np.ndarray, view: View) -> np.ndarray:
        """Each track's distance along the optical axis, NaN where unknown."""
        out = np.full(len(x), np.nan)
        if not self.k:
            return out
        pos = x[:, self.m]
        if self.config.position == "ground" and view.ground is not None:
            out = view.ground.depth(pos)
        elif self.config.position == "camera":
            out = (view.camera or NOMINAL_CAMERA).depth(pos)
        return out

    def camera_points(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray] | None:
        """Each track's metric position and covariance in camera metres, for a debugger to draw (None: unknown)."""
        if not self.k:
            return None
        out = self.to_camera(x[:, self.m], P[:, self.m, self.m], view)
        if out is not None:
            unknown = ~located(P)
            out[0][unknown] = np.nan
        return out

    def to_camera(self, pos: np.ndarray, cov: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray] | None:
        """Metric positions ``(N, k)`` and covariances in camera metres, ``(N, 3)`` and ``(N, 3, 3)`` (None: unknown)."""
        if self.config.position == "ground" and view.ground is not None:
            return view.ground.to_camera(pos, cov)
        if self.config.position == "camera":
            return (view.camera or NOMINAL_CAMERA).to_camera(pos, cov)
        return None

    def gate_regions(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray, gate: float, view: View) -> np.ndarray | None:
        """Each track's metric gate in camera metres ``(N, 3, 3)``: the covariance whose one-sigma ellipsoid
        around the track is where ``Mahalanobis^2 + log det S <= gate``, with ``S`` the track's covariance plus
        the noise a detection would have at its predicted ``boxes`` (NaN: not located, or an empty gate)."""
        if not self.k:
            return None
        u = (boxes[:, 0] + boxes[:, 3]) / 2.0
        h = boxes[:, 4] - boxes[:, 1]
        _, noise = self.locate(boxes, u, h, view)
        if noise is None:
            return None
        S = P[:, self.m, self.m] + noise
        with np.errstate(invalid="ignore", divide="ignore"):  # a box without a placement has NaN noise
            _, logdet = costs.mahalanobis_logdet(np.zeros((len(S), self.k)), S)
            room = gate - logdet  # the Mahalanobis^2 left inside the gate
        region = S * room[:, None, None]
        region[~(located(P) & np.isfinite(room) & (room > 0))] = np.nan  # det <= 0 or no placement: no gate
        out = self.to_camera(x[:, self.m], region, view)
        return None if out is None else out[1]
