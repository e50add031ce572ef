"""What a tracker may know of the camera in one frame: the ground plane, a calibrated pose, the image motion.

Pure geometry on arrays. The sources and depth sources of ``sort3d_viz`` build a ``View`` per frame;
the tracker uses it to measure detections in metres (with their image noise carried through the
projection's Jacobian) and to carry its predictions along when the camera moves. A tracker given
no view, or an empty one, works in the image alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _check(matrix: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
    a = np.asarray(matrix, dtype=float)
    if a.shape != shape or not np.isfinite(a).all():
        raise ValueError(f"{what} must be a finite {shape[0]}x{shape[1]} matrix, got shape {a.shape}")
    return a


@dataclass(frozen=True)
class GroundPlane:
    """A homography from the ground plane (world ``z = 0``, metres) to pixels.

    Built as ``K [r1 r2 t]`` from a calibrated camera, its third row gives each ground point's
    camera depth, which is how the tracker orders people front to back.
    """

    to_image: np.ndarray  #: (3, 3): ``(x, y, 1) -> (u w, v w, w)`` with ``w`` the camera depth
    #: (3, 3) intrinsics of the camera, when known: ground points can then be placed in camera metres
    K: np.ndarray | None = None
    _from_image: np.ndarray = field(init=False, repr=False, compare=False)
    #: ``K^-1 to_image``, worked out on the first :meth:`to_camera` (a step asks four times)
    _to_camera: np.ndarray | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        A = _check(self.to_image, (3, 3), "a ground-plane homography")
        if abs(np.linalg.det(A)) < 1e-12:
            raise ValueError("a ground-plane homography must be invertible (the camera must see the ground)")
        object.__setattr__(self, "to_image", A)
        object.__setattr__(self, "_from_image", np.linalg.inv(A))

    @property
    def from_image(self) -> np.ndarray:
        """(3, 3): the inverse homography, ``(u, v, 1) -> (x w', y w', w')`` (read-only use)."""
        return self._from_image

    @classmethod
    def from_camera(cls, K: np.ndarray, world_to_camera: np.ndarray) -> GroundPlane:
        """The ground plane seen by a pinhole camera: intrinsics ``K`` and a 3x4 (or 4x4) world-to-camera pose."""
        T = np.asarray(world_to_camera, float)[:3]
        K = np.asarray(K, float)
        return cls(K @ T[:, [0, 1, 3]], K)

    def locate(self, u: np.ndarray, v: np.ndarray, cov_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground points ``(M, 2)`` under pixels ``(u, v)``, their covariances ``(M, 2, 2)`` and which lie below the horizon.

        ``cov_uv`` ``(M, 2, 2)`` is the pixels' noise, mapped through the Jacobian of the inverse
        homography (UCMCTrack's mapping). Pixels at or above the horizon get NaN.
        """
        Ai = self._from_image
        xy, ok, b, gamma = self._ground_points(u, v)
        J = gamma[:, None, None] * Ai[None, :2, :2] - (gamma**2)[:, None, None] * b[:, :2, None] * Ai[None, 2:3, :2]
        cov = J @ cov_uv @ np.swapaxes(J, 1, 2)
        cov[~ok] = np.nan
        return xy, cov, ok

    def locate_points(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`locate` without the covariances: ground points ``(M, 2)`` (NaN at or above the horizon) and which are valid."""
        xy, ok, _, _ = self._ground_points(u, v)
        return xy, ok

    def _ground_points(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Ground points of pixels, which are valid, and the homography's product and 1/w (for the Jacobian)."""
        uv1 = np.stack([u, v, np.ones_like(u)], axis=1)
        b = uv1 @ self._from_image.T
        with np.errstate(divide="ignore", invalid="ignore"):
            gamma = 1.0 / b[:, 2]
        xy = b[:, :2] * gamma[:, None]
        ok = np.isfinite(gamma) & (self.depth(xy) > 0)
        xy[~ok] = np.nan
        return xy, ok, b, gamma

    def project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``(N, 2)`` of ground points ``(N, 2)`` and their camera depths ``(N,)``."""
        return _pixels(self._homogeneous(xy))

    def depth(self, xy: np.ndarray) -> np.ndarray:
        """Camera depth (metres along the optical axis) of ground points ``(N, 2)``."""
        return xy @ self.to_image[2, :2] + self.to_image[2, 2]

    def to_camera(self, xy: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Ground points ``(N, 2)`` and covariances in camera metres, ``(N, 3)`` and ``(N, 3, 3)`` (None without ``K``).

        With ``to_image = K [r1 r2 t]``, ``K^-1 to_image`` maps ``(x, y, 1)`` to the point in the camera frame.
        """
        if self.K is None:
            return None
        M = self._to_camera
        if M is None:
            M = np.linalg.solve(self.K, self.to_image)
            object.__setattr__(self, "_to_camera", M)
        points = np.column_stack([xy, np.ones(len(xy))]) @ M.T
        J = M[:, :2]
        return points, J[None] @ cov @ J.T[None]

    def project_jacobian(self, xy: np.ndarray) -> np.ndarray:
        """d(u, v)/d(x, y) at ground points, ``(N, 2, 2)``."""
        return self._jacobian(self._homogeneous(xy))

    def project_with_jacobian(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`project` and :meth:`project_jacobian` of the same points from one product: pixels, depths, Jacobians."""
        p = self._homogeneous(xy)
        with np.errstate(divide="ignore", invalid="ignore"):  # points behind the camera: their rows are not used
            return (*_pixels(p), self._jacobian(p))

    def _homogeneous(self, xy: np.ndarray) -> np.ndarray:
        """``(u w, v w, w)`` of ground points ``(N, 2)``: the homography applied, not yet divided."""
        return np.column_stack([xy, np.ones(len(xy))]) @ self.to_image.T

    def _jacobian(self, p: np.ndarray) -> np.ndarray:
        A = self.to_image
        w = p[:, 2]
        return (A[None, :2, :2] * w[:, None, None] - p[:, :2, None] * A[None, 2:3, :2]) / (w**2)[:, None, None]


def _pixels(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels and camera depths of homogeneous image points ``(N, 3)`` (non-finite at or behind the camera)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return p[:, :2] / p[:, 2:3], p[:, 2]


def back_project(K: np.ndarray, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points ``(M, 3)`` of pixels ``(u, v)`` at ``depth`` along the optical axis, and the Jacobian
    d(X, Y, Z)/d(u, v, depth) ``(M, 3, 3)`` that carries pixel and depth noise into metres: the one
    back-projection, the tracker's and the recording's."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    x = (u - cx) / fx
    y = (v - cy) / fy
    cam = np.stack([x * depth, y * depth, depth], axis=1)
    J = np.zeros((len(u), 3, 3))
    J[:, 0, 0] = depth / fx
    J[:, 0, 2] = x
    J[:, 1, 1] = depth / fy
    J[:, 1, 2] = y
    J[:, 2, 2] = 1.0
    return cam, J


@dataclass(frozen=True)
class CameraPose:
    """A calibrated pinhole camera and where it stands: pixels with depth <-> world metres.

    Camera axes are right, down, forward (depth along the optical axis); ``camera_to_world`` puts
    camera points in a world frame that stays put while the camera moves (identity: the camera's own).
    """

    K: np.ndarray  #: (3, 3) intrinsics
    camera_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))  #: (4, 4) or (3, 4)

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _check(self.K, (3, 3), "camera intrinsics"))
        T = np.asarray(self.camera_to_world, float)
        if T.shape == (3, 4):
            T = np.vstack([T, [0.0, 0.0, 0.0, 1.0]])
        object.__setattr__(self, "camera_to_world", _check(T, (4, 4), "a camera-to-world pose"))

    @property
    def rotation(self) -> np.ndarray:
        """Camera to world (columns: the camera's right, down and forward in world axes); ``PinholeCamera``
        holds the inverse, world to camera, as ``rotation_world_to_camera``."""
        return self.camera_to_world[:3, :3]

    @property
    def centre(self) -> np.ndarray:
        return self.camera_to_world[:3, 3]

    def locate(
        self, u: np.ndarray, v: np.ndarray, depth: np.ndarray, var_u: np.ndarray, var_v: np.ndarray, var_depth: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points ``(M, 3)`` of pixels at depths, their covariances ``(M, 3, 3)`` and which are valid (depth > 0)."""
        cam, J = back_project(self.K, u, v, depth)
        J = self.rotation[None] @ J
        D = np.zeros((len(u), 3, 3))
        D[:, 0, 0], D[:, 1, 1], D[:, 2, 2] = var_u, var_v, var_depth
        world = cam @ self.rotation.T + self.centre
        ok = np.isfinite(depth) & (depth > 0)
        world[~ok] = np.nan
        cov = J @ D @ np.swapaxes(J, 1, 2)
        cov[~ok] = np.nan
        return world, cov, ok

    def project(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``(N, 2)`` of world points ``(N, 3)`` and their camera depths ``(N,)``."""
        cam = (xyz - self.centre) @ self.rotation
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = cam[:, :2] / cam[:, 2:3]
        uv = uv @ self.K[:2, :2].T + self.K[:2, 2]
        return uv, cam[:, 2]

    def depth(self, xyz: np.ndarray) -> np.ndarray:
        """Camera depth of world points ``(N, 3)``."""
        return (xyz - self.centre) @ self.rotation[:, 2]

    def to_camera(self, xyz: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points ``(N, 3)`` and covariances in the camera frame."""
        R = self.rotation
        return (xyz - self.centre) @ R, R.T[None] @ cov @ R[None]


@dataclass(frozen=True)
class View:
    """The geometry of one frame; every part is optional."""

    ground: GroundPlane | None = None  #: people stand on this plane: detections are located by their feet
    camera: CameraPose | None = None  #: depth is measured: detections are located in 3D from their depth
    #: (2, 3) affine carrying the previous frame's pixels into this frame's (global motion compensation)
    image_motion: np.ndarray | None = None
    #: ``(width, height)`` of the image: a box cut by its bottom edge has no visible feet
    image_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.image_motion is not None:
            object.__setattr__(self, "image_motion", _check(self.image_motion, (2, 3), "an image motion"))


#: A frame with no geometry at all: trackers work in the image.
NO_VIEW = View()
