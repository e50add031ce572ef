"""Vectorised affinities between track predictions and detections (all ``(N tracks, M dets)``)."""

from __future__ import annotations

import numpy as np
from scipy.special import gammaincinv


def chi2_quantile(p: float, dof: int) -> float:
    """The chi-square quantile (``scipy.stats.chi2.ppf``, by its own formula, bit for bit), without importing
    ``scipy.stats``: that import took 0.6 s of every run's start-up."""
    return float(2.0 * gammaincinv(dof / 2.0, p))


#: above this many pairs, only boxes whose x-ranges overlap are compared (the rest are exactly 0)
SPARSE_PAIRS = 5_000


def iou_2d_pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of paired rows of ``a`` and ``b`` (same shape), in the original SORT's arithmetic."""
    w = np.maximum(0.0, np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]))
    h = np.maximum(0.0, np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]))
    inter = w * h
    area_a = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1])
    area_b = (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])
    return inter / (area_a + area_b - inter)


def height_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(N, M)``: how much two boxes' vertical extents overlap, over the extent of both (Hybrid-SORT's height
    modulation of IoU; negative for boxes apart). Boxes ``[x1, y1, x2, y2]``."""
    top = np.maximum(a[:, None, 1], b[None, :, 1])
    bottom = np.minimum(a[:, None, 3], b[None, :, 3])
    span = np.maximum(a[:, None, 3], b[None, :, 3]) - np.minimum(a[:, None, 1], b[None, :, 1])
    return (bottom - top) / span


def buffered(boxes: np.ndarray, scale: float) -> np.ndarray:
    """``[x1, y1, x2, y2]`` boxes grown by ``scale`` times their width and height on every side (C-BIoU's buffer):
    boxes that moved apart a little still overlap, so the cost keeps telling near from far."""
    w, h = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    return np.stack([boxes[:, 0] - scale * w, boxes[:, 1] - scale * h, boxes[:, 2] + scale * w, boxes[:, 3] + scale * h], axis=1)


def iou_2d_rows(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """:func:`iou_2d_pairs` of every track with every detection, boxes given as coordinate rows ``(4, N)``
    and ``(4, M)``: the same arithmetic in fewer, contiguous array calls (each box's area once) — at a
    few boxes a frame the calls are the cost."""
    t, d = tracks[:, :, None], dets[:, None, :]
    w = np.minimum(t[2], d[2])
    w -= np.maximum(t[0], d[0])
    h = np.minimum(t[3], d[3])
    h -= np.maximum(t[1], d[1])
    np.maximum(w, 0.0, out=w)
    np.maximum(h, 0.0, out=h)
    w *= h
    union = ((t[2] - t[0]) * (t[3] - t[1])) + ((d[2] - d[0]) * (d[3] - d[1]))
    union -= w
    return np.divide(w, union, out=union)


def iou_2d_candidates(tracks: np.ndarray, dets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the track/detection pairs whose x-ranges overlap (sorted sweep).

    Every pair left out has an image IoU of exactly 0, so callers may work on these pairs alone.
    """
    n = len(tracks)
    order = np.argsort(dets[:, 0], kind="stable")
    x1_sorted = dets[order, 0]
    widest = float(np.max(dets[:, 2] - dets[:, 0])) if len(dets) else 0.0
    lo = np.searchsorted(x1_sorted, tracks[:, 0] - widest, side="left")
    hi = np.searchsorted(x1_sorted, tracks[:, 2], side="right")
    counts = np.maximum(hi - lo, 0)
    rows = np.repeat(np.arange(n), counts)
    starts = np.repeat(lo - np.cumsum(counts) + counts, counts)
    return rows, order[np.arange(len(rows)) + starts]


def iou_2d(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """Image IoU of ``[x1, y1, x2, y2]`` boxes; ``(N, 4)`` x ``(M, 4)`` -> ``(N, M)``.

    Same arithmetic as the original SORT's ``iou_batch`` so that thresholds decide identically.
    For many boxes only the pairs from :func:`iou_2d_candidates` are computed; every other entry
    is exactly the 0 the dense formula would give.
    """
    n, m = len(tracks), len(dets)
    if n * m <= SPARSE_PAIRS:
        return iou_2d_rows(tracks.T, dets.T)
    rows, cols = iou_2d_candidates(tracks, dets)
    out = np.zeros((n, m))
    out[rows, cols] = iou_2d_pairs(tracks[rows], dets[cols])
    return out


def iou_3d(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """Volume IoU of axis-aligned ``[x1, y1, z1, x2, y2, z2]`` boxes (the seed's descriptor box).

    A box with no extent along an axis has zero volume; two such boxes have IoU 0, not NaN.
    """
    return iou_3d_pairs(tracks[:, None, :], dets[None, :, :])


def iou_3d_pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Volume IoU of broadcast rows of ``a`` and ``b``."""
    inter = np.ones(np.broadcast_shapes(a.shape[:-1], b.shape[:-1]))
    vol_a = np.ones(a.shape[:-1])
    vol_b = np.ones(b.shape[:-1])
    for k in range(3):
        lo = np.maximum(a[..., k], b[..., k])
        hi = np.minimum(a[..., k + 3], b[..., k + 3])
        inter = inter * np.maximum(0.0, hi - lo)
        vol_a = vol_a * np.maximum(0.0, a[..., k + 3] - a[..., k])
        vol_b = vol_b * np.maximum(0.0, b[..., k + 3] - b[..., k])
    union = vol_a + vol_b - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def euclidean(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """Euclidean distance between points ``(N, k)`` and ``(M, k)``."""
    if len(tracks) == 0 or len(dets) == 0:
        return np.zeros((len(tracks), len(dets)))
    from scipy.spatial.distance import cdist  # here: importing scipy.spatial costs 0.3 s at start-up, for one tracker

    return cdist(tracks, dets)


def depth_consistency(
    pred_z: np.ndarray,
    pred_var: np.ndarray,
    det_z: np.ndarray,
    det_var: np.ndarray,
    rows: np.ndarray | None = None,
    cols: np.ndarray | None = None,
) -> np.ndarray:
    """Normalised squared depth difference ``(z_t - z_d)^2 / (var_t + var_d)``, ``(N, M)``.

    It is a 1-dof chi-square statistic when both variances are honest, so it can gate directly.
    Given index arrays ``rows`` and ``cols``, it is computed for ``(rows[k], cols[k])`` (broadcast).
    """
    if rows is not None and cols is not None:
        diff = pred_z[rows] - det_z[cols]
        return diff * diff / (pred_var[rows] + det_var[cols])
    diff = pred_z[:, None] - det_z[None, :]
    return diff * diff / (pred_var[:, None] + det_var[None, :])


def mahalanobis_logdet(diff: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distances and ``log det S`` of differences ``(..., k)`` under covariances ``(..., k, k)``.

    Closed forms for 2x2 (the ground plane) and 3x3 (3D) matrices, where nearly all of the association's
    arithmetic goes; Cholesky for any other size.
    """
    if diff.shape[-1] == 2:
        a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        det = a * c - b * b
        x, y = diff[..., 0], diff[..., 1]
        return (c * x * x - 2.0 * b * x * y + a * y * y) / det, np.log(det)
    if diff.shape[-1] == 3:  # the adjugate: 3D positions (depth maps, KITTI)
        s = S
        c00 = s[..., 1, 1] * s[..., 2, 2] - s[..., 1, 2] * s[..., 2, 1]
        c01 = s[..., 1, 2] * s[..., 2, 0] - s[..., 1, 0] * s[..., 2, 2]
        c02 = s[..., 1, 0] * s[..., 2, 1] - s[..., 1, 1] * s[..., 2, 0]
        c11 = s[..., 0, 0] * s[..., 2, 2] - s[..., 0, 2] * s[..., 2, 0]
        c12 = s[..., 0, 1] * s[..., 2, 0] - s[..., 0, 0] * s[..., 2, 1]
        c22 = s[..., 0, 0] * s[..., 1, 1] - s[..., 0, 1] * s[..., 1, 0]
        det = s[..., 0, 0] * c00 + s[..., 0, 1] * c01 + s[..., 0, 2] * c02
        x, y, z = diff[..., 0], diff[..., 1], diff[..., 2]
        q = c00 * x * x + c11 * y * y + c22 * z * z + 2.0 * (c01 * x * y + c02 * x * z + c12 * y * z)
        return q / det, np.log(det)
    L = np.linalg.cholesky(S)
    sol = np.linalg.solve(L, diff[..., None])[..., 0]
    return np.sum(sol * sol, axis=-1), 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
