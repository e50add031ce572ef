"""Geometry for drawing tracker state in 3D: boxes from descriptors, covariance ellipsoids."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from ..camera import PinholeCamera


@lru_cache(maxsize=32)
def chi_scale(confidence: float, dof: int) -> float:
    """Radius, in standard deviations, that holds ``confidence`` of a ``dof``-dimensional Gaussian."""
    return float(np.sqrt(chi2.ppf(confidence, dof)))


def boxes_in_camera(camera: PinholeCamera, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[x1, y1, z1, x2, y2, z2]`` descriptor boxes -> camera-frame (centres, half sizes) in metres.

    The image box is back-projected at the middle of its depth range; rows without depth are NaN.
    """
    boxes = np.asarray(boxes, float).reshape(-1, 6)
    z = (boxes[:, 2] + boxes[:, 5]) / 2.0
    u = (boxes[:, 0] + boxes[:, 3]) / 2.0
    v = (boxes[:, 1] + boxes[:, 4]) / 2.0
    centres = camera.backproject(u, v, z)
    half = np.stack(
        [
            (boxes[:, 3] - boxes[:, 0]) * z / camera.fx / 2.0,
            (boxes[:, 4] - boxes[:, 1]) * z / camera.fy / 2.0,
            np.maximum((boxes[:, 5] - boxes[:, 2]) / 2.0, 0.05),
        ],
        axis=1,
    )
    return centres.reshape(-1, 3), half


def covariance_ellipsoids(
    camera: PinholeCamera, means_uvd: np.ndarray, covs_uvd: np.ndarray, confidence: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Confidence ellipsoids of ``(u px, v px, depth m)`` Gaussians, mapped to camera metres.

    The covariance is carried through the back-projection's Jacobian; returns centres ``(N, 3)``,
    half sizes ``(N, 3)`` (semi-axes at ``confidence`` under a 3-dof chi-square) and quaternions
    ``(N, 4)`` as ``xyzw``.
    """
    means_uvd = np.asarray(means_uvd, float).reshape(-1, 3)
    n = len(means_uvd)
    if n == 0:
        return np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 4))
    u, v, d = means_uvd.T
    J = camera.backproject_jacobian(u, v, d)
    cov = J @ covs_uvd @ np.swapaxes(J, 1, 2)
    vals, vecs = np.linalg.eigh(cov)
    flip = np.linalg.det(vecs) < 0
    vecs[flip, :, 0] *= -1  # a proper rotation
    half = np.sqrt(np.clip(vals, 0.0, None)) * chi_scale(confidence, 3)
    quats = Rotation.from_matrix(vecs).as_quat()
    return camera.backproject(u, v, d), half, quats


def ellipse_half_sizes(covs_uv: np.ndarray, confidence: float) -> np.ndarray:
    """Axis-aligned half sizes of 2D confidence ellipses (the image models keep u and v independent)."""
    return np.sqrt(np.stack([covs_uv[:, 0, 0], covs_uv[:, 1, 1]], axis=1)) * chi_scale(confidence, 2)
