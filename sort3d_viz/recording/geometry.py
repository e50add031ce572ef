"""Geometry for drawing tracker state in 3D: boxes from descriptors, covariance ellipsoids."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

from tracker.costs import chi2_quantile
from tracker.view import back_project

from ..camera import PinholeCamera


@lru_cache(maxsize=32)
def chi_scale(confidence: float, dof: int) -> float:
    """Radius, in standard deviations, that holds ``confidence`` of a ``dof``-dimensional Gaussian."""
    return float(np.sqrt(chi2_quantile(confidence, dof)))


def boxes_in_camera(camera: PinholeCamera, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[x1, y1, z1, x2, y2, z2]`` descriptor boxes -> camera-frame (centres, half sizes) in metres.

    The image box is back-projected at the middle of its depth range; rows without depth are NaN.
    """
    boxes = np.asarray(boxes, float).reshape(-1, 6)
    x1, y1, z1, x2, y2, z2 = boxes.T
    z = (z1 + z2) / 2.0
    centres = np.empty((len(boxes), 3))
    centres[:, 0] = ((x1 + x2) / 2.0 - camera.cx) * z / camera.fx
    centres[:, 1] = ((y1 + y2) / 2.0 - camera.cy) * z / camera.fy
    centres[:, 2] = z
    half = np.empty((len(boxes), 3))
    half[:, 0] = (x2 - x1) * z / (2.0 * camera.fx)
    half[:, 1] = (y2 - y1) * z / (2.0 * camera.fy)
    np.maximum((z2 - z1) / 2.0, 0.05, out=half[:, 2])
    return centres, half


def covariance_ellipsoids(
    camera: PinholeCamera, means_uvd: np.ndarray, covs_uvd: np.ndarray, confidence: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Confidence ellipsoids of ``(u px, v px, depth m)`` Gaussians, mapped to camera metres.

    The covariance is carried through the back-projection's Jacobian; returns centres ``(N, 3)``,
    half sizes ``(N, 3)`` (semi-axes at ``confidence`` under a 3-dof chi-square) and quaternions
    ``(N, 4)`` as ``xyzw``.
    """
    means_uvd = np.asarray(means_uvd, float).reshape(-1, 3)
    if len(means_uvd) == 0:
        return np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 4))
    u, v, d = means_uvd.T
    centres, J = back_project(camera.K, u, v, d)  # the points and their Jacobian in one pass
    half, quats = ellipsoid_axes(J @ covs_uvd @ np.swapaxes(J, 1, 2), confidence)
    return centres, half, quats


def ellipsoid_axes(covs: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes ``(N, 3)`` at ``confidence`` (3-dof chi-square) and orientations ``(N, 4)`` ``xyzw`` of 3D covariances."""
    covs = np.asarray(covs, float).reshape(-1, 3, 3)
    if len(covs) == 0:
        return np.empty((0, 3)), np.empty((0, 4))
    vals, vecs = np.linalg.eigh(covs)
    flip = np.linalg.det(vecs) < 0
    vecs[flip, :, 0] *= -1  # a proper rotation, orthonormal already: scipy need not orthogonalise it again
    return np.sqrt(np.clip(vals, 0.0, None)) * chi_scale(confidence, 3), Rotation.from_matrix(vecs, assume_valid=True).as_quat()


def ellipse_half_sizes(covs_uv: np.ndarray, confidence: float) -> np.ndarray:
    """Axis-aligned half sizes of 2D confidence ellipses (the image models keep u and v independent)."""
    return np.sqrt(np.stack([covs_uv[:, 0, 0], covs_uv[:, 1, 1]], axis=1)) * chi_scale(confidence, 2)


#: Ellipsoids whose near side comes closer to the camera than this (metres) are not drawn.
NEAR_PLANE = 0.1


def in_front_of_camera(centres: np.ndarray, half: np.ndarray, quats_xyzw: np.ndarray, near: float = NEAR_PLANE) -> np.ndarray:
    """Which ellipsoids lie wholly in front of the camera (every point at depth > ``near``).

    A new track's depth is barely known, so its ellipsoid can reach from behind the camera into the
    scene; drawn, it means nothing and hides the rest. Only ellipsoids inside the view are kept.
    """
    if len(centres) == 0:
        return np.zeros(0, bool)
    x, y, z, w = quats_xyzw.T
    # third row of each rotation matrix: how each principal axis moves depth
    row = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)
    reach = np.sqrt(np.sum((row * half) ** 2, axis=1))
    return np.isfinite(reach) & (centres[:, 2] - reach > near)
