"""Pinhole camera with a pose: projection, back-projection and per-pixel rays.

Camera coordinates follow Rerun's RDF convention (x right, y down, z forward); depth means the
camera z coordinate in metres. World coordinates are x right, y forward on the ground, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tracker.view import CameraPose, GroundPlane, back_project


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics ``fx, fy, cx, cy`` (pixels), image size, and the world-to-camera pose."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    #: world -> camera rotation (rows: camera right, down, forward expressed in world axes)
    rotation_world_to_camera: np.ndarray = field(default_factory=lambda: np.eye(3))
    #: camera centre in world coordinates
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def nominal(cls, width: int | None, height: int | None) -> PinholeCamera:
        """The one camera assumed where a sequence has no calibration (focal = image width, principal point at
        the centre, 1920x1080 when the size is unknown): the tracker places depth with it and the recording draws
        with it, so what the tracker puts where is where it is drawn."""
        w, h = width or 1920, height or 1080
        return cls(fx=float(w), fy=float(w), cx=w / 2.0, cy=h / 2.0, width=w, height=h)

    @classmethod
    def looking_at_ground(cls, width: int, height: int, focal: float, height_m: float, pitch_deg: float) -> PinholeCamera:
        """A camera ``height_m`` above the ground at the world origin, looking along +y, pitched down."""
        p = math.radians(pitch_deg)
        right = np.array([1.0, 0.0, 0.0])
        forward = np.array([0.0, math.cos(p), -math.sin(p)])
        down = np.cross(forward, right)
        return cls(
            fx=focal, fy=focal, cx=width / 2.0, cy=height / 2.0, width=width, height=height,
            rotation_world_to_camera=np.stack([right, down, forward]), centre=np.array([0.0, 0.0, height_m]),
        )

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, float) - self.centre) @ self.rotation_world_to_camera.T

    def camera_to_world(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, float) @ self.rotation_world_to_camera + self.centre

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(N, 3)`` -> pixels ``(N, 2)``."""
        p = np.asarray(points_cam, float)
        return np.stack([self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], axis=1)

    def backproject(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels with depth -> camera-frame points ``(N, 3)`` (the tracker's ``back_project``)."""
        u, v, depth = (np.asarray(a, float).reshape(-1) for a in (u, v, depth))
        return back_project(self.K, u, v, depth)[0]

    def pixel_rays_world(self, us: np.ndarray, vs: np.ndarray) -> np.ndarray:
        """World-frame ray directions (unnormalised, camera-z component 1) through pixels."""
        d_cam = np.stack([(us - self.cx) / self.fx, (vs - self.cy) / self.fy, np.ones_like(us, dtype=float)], axis=-1)
        return d_cam @ self.rotation_world_to_camera

    @property
    def world_to_camera_matrix(self) -> np.ndarray:
        """3x4 ``[R | t]`` taking world points to camera points."""
        return np.hstack([self.rotation_world_to_camera, (-self.rotation_world_to_camera @ self.centre)[:, None]])

    def ground_plane(self) -> GroundPlane:
        """The tracker's view of this camera's ground plane (world ``z = 0``)."""
        return GroundPlane.from_camera(self.K, self.world_to_camera_matrix)

    def moved_to(self, camera_to_world: np.ndarray | None) -> PinholeCamera:
        """The same camera standing at another pose (a 4x4 camera-to-world); itself when None."""
        if camera_to_world is None:
            return self
        T = np.asarray(camera_to_world, float)
        return PinholeCamera(self.fx, self.fy, self.cx, self.cy, self.width, self.height, rotation_world_to_camera=T[:3, :3].T.copy(), centre=T[:3, 3].copy())

    def pose(self, camera_to_world: np.ndarray | None = None) -> CameraPose:
        """The tracker's view of this camera; ``camera_to_world`` places it in a world that stays put (default: its own frame)."""
        return CameraPose(self.K, np.eye(4) if camera_to_world is None else camera_to_world)

    @classmethod
    def from_world_to_camera(cls, K: np.ndarray, R: np.ndarray, t: np.ndarray, width: int, height: int) -> PinholeCamera:
        """A camera from intrinsics and the world-to-camera transform ``x_cam = R x_world + t``."""
        R = np.asarray(R, float)
        return cls(
            fx=float(K[0, 0]), fy=float(K[1, 1]), cx=float(K[0, 2]), cy=float(K[1, 2]), width=width, height=height,
            rotation_world_to_camera=R, centre=-R.T @ np.asarray(t, float).reshape(3),
        )
