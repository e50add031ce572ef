"""The top view and where the views open: the camera frame seen from straight above, framed on the people.

The top view is a 3D view of ``world/camera/scene`` (camera metres: x right, y down, z forward) whose eye
looks down the world's up where the camera is calibrated (the ground plane seen from above), else down
the camera's y axis (the X–Z plane). It draws what the
3D view holds (tracks, covariance ellipsoids, matches, trails, markers) and, for it alone, each
prediction's metric gate and each detection's placed foot point with its noise. A 3D view and not a 2D
one because Rerun's 2D ellipses cannot turn: drawn as outlines, the ellipses tripled a recording's size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import PinholeCamera

#: the smallest spread the views frame, in metres (one person, or people in a row)
LEAST_EXTENT = 3.0


@dataclass(frozen=True)
class Framing:
    """Where the people are in the camera frame, for the 3D and top views to open on."""

    centre: tuple[float, float, float]  #: metres, camera frame
    extent: float  #: the larger of their spreads across (x) and along (z) the view, metres

    @staticmethod
    def of(points: np.ndarray, with_camera: bool = False) -> Framing | None:
        """The framing of camera points ``(N, 3)`` (the finite ones in front of the camera; None: there are none),
        ``with_camera`` taking in the camera too (the top view: the people as they stand before it)."""
        p = points[np.isfinite(points).all(axis=1)]
        p = p[p[:, 2] > 0]
        if len(p) == 0:
            return None
        if with_camera:
            p = np.vstack([p, np.repeat([[0.0, float(np.median(p[:, 1])), 0.0]], max(1, len(p) // 10), axis=0)])
        lo, hi = np.percentile(p, 5, axis=0), np.percentile(p, 95, axis=0)
        centre = (lo + hi) / 2.0
        extent = float(max(LEAST_EXTENT, hi[0] - lo[0], hi[2] - lo[2]))
        return Framing((float(centre[0]), float(centre[1]), float(centre[2])), extent)

    def top_eye(self) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
        """The top view's eye in the camera frame (no ground known): straight above the people (up is -y), far
        enough to see them all, the camera's forward (z) up the screen."""
        x, y, z = self.centre
        return (x, y - self.height(), z), (x, y, z), (0.0, 0.0, 1.0)

    def world_top_eye(self, centre: np.ndarray, forward: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
        """The top view's eye in a z-up world (``centre`` there, ``forward`` the camera's optical axis): straight
        above the people, the optical axis along the ground up the screen."""
        ahead = _ahead(forward)
        return _tuple(np.asarray(centre, float) + [0.0, 0.0, self.height()]), _tuple(centre), _tuple(ahead)

    def height(self) -> float:
        """How high above the people the top view's eye is: enough to see them all."""
        return 1.3 * self.extent + 2.0

    def scene_eye(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The 3D view's eye position and target: behind and above the people, looking at them."""
        x, y, z = self.centre
        d = self.extent + 2.0
        return (x, y - 0.8 * d, z - 1.1 * d), (x, y, z)

    def world_eye(self, centre: np.ndarray, forward: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """:meth:`scene_eye` in a z-up world: behind the people along the camera's optical axis on the ground
        (``centre`` and ``forward`` in the world), above them, looking at them."""
        d = self.extent + 2.0
        eye = np.asarray(centre, float) - 1.1 * d * _ahead(forward) + np.array([0.0, 0.0, 0.8 * d])
        return _tuple(eye), _tuple(centre)


def _ahead(forward: np.ndarray) -> np.ndarray:
    """The optical axis along the ground of a z-up world, as a unit vector (+y for a camera looking straight down)."""
    ahead = np.array([forward[0], forward[1], 0.0])
    n = float(np.linalg.norm(ahead))
    return ahead / n if n > 1e-6 else np.array([0.0, 1.0, 0.0])


def _tuple(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def field_of_view(camera: PinholeCamera, far: float) -> np.ndarray:
    """The image's left and right edges on the camera's horizontal plane out to ``far`` metres: ``(3, 3)``, one strip."""
    left, right = -camera.cx / camera.fx * far, (camera.width - camera.cx) / camera.fx * far
    return np.array([[left, 0.0, far], [0.0, 0.0, 0.0], [right, 0.0, far]])


def view_depth(points: np.ndarray, least: float = 5.0) -> float:
    """How far the field of view is drawn: half as far again as the farthest finite point (at least ``least`` metres)."""
    z = points[:, 2][np.isfinite(points).all(axis=1)]
    z = z[z > 0]
    return float(max(least, 1.5 * z.max())) if len(z) else least
