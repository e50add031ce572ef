"""Geometry for drawing tracker state in 3D: boxes from descriptors, covariance ellipsoids."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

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
    vecs[flip, :, 0] *= -1  # a proper rotation
    return np.sqrt(np.clip(vals, 0.0, None)) * chi_scale(confidence, 3), quaternions_xyzw(vecs)


def ellipse_half_sizes(covs_uv: np.ndarray, confidence: float) -> np.ndarray:
    """Axis-aligned half sizes of 2D confidence ellipses (the image models keep u and v independent)."""
    return np.sqrt(np.stack([covs_uv[:, 0, 0], covs_uv[:, 1, 1]], axis=1)) * chi_scale(confidence, 2)


def quaternions_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(N, 4)`` as ``xyzw`` of proper rotation matrices ``(N, 3, 3)``.

    Shepperd's method, vectorised without branches: all four candidate quaternions are formed and,
    per matrix, the one built from the largest component is kept, so nothing divides by a small
    number. For the few matrices drawn per frame this is far cheaper than scipy's conversion.
    """
    R = np.asarray(R, float).reshape(-1, 3, 3)
    r00, r01, r02 = R[:, 0, 0], R[:, 0, 1], R[:, 0, 2]
    r10, r11, r12 = R[:, 1, 0], R[:, 1, 1], R[:, 1, 2]
    r20, r21, r22 = R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]
    tr = r00 + r11 + r22
    # cand[:, k]: the quaternion (x, y, z, w) scaled by 4 * q_k, computed from the component q_k.
    n = len(R)
    cand = np.empty((n, 4, 4))
    sx, sy, sz = r21 - r12, r02 - r20, r10 - r01
    pxy, pxz, pyz = r01 + r10, r02 + r20, r12 + r21
    cand[:, 0, 0], cand[:, 0, 1], cand[:, 0, 2], cand[:, 0, 3] = 1 + 2 * r00 - tr, pxy, pxz, sx
    cand[:, 1, 0], cand[:, 1, 1], cand[:, 1, 2], cand[:, 1, 3] = pxy, 1 + 2 * r11 - tr, pyz, sy
    cand[:, 2, 0], cand[:, 2, 1], cand[:, 2, 2], cand[:, 2, 3] = pxz, pyz, 1 + 2 * r22 - tr, sz
    cand[:, 3, 0], cand[:, 3, 1], cand[:, 3, 2], cand[:, 3, 3] = sx, sy, sz, 1 + tr
    best = np.argmax(np.stack([r00, r11, r22, tr], axis=1), axis=1)
    q = cand[np.arange(n), best]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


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
