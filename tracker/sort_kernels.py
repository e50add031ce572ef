"""``sort2d``'s per-frame arithmetic as compiled kernels, each beside the numpy reference it equals.

The fused SORT step (``sort_fused``) keeps every track as one column of floats: state ``[u, v, s, r, du,
dv, ds, 0]`` and, per measured component, the covariance blocks position variance, position-velocity and
velocity variance. At MOT15's six boxes a frame its numpy calls cost more than their arithmetic, so the
four concepts of a frame — predict, the predicted boxes, the IoU block, the Kalman update — are each one
numba kernel (``cache=True``, compiled on first use) doing the reference's arithmetic in the reference's
order, track by track: ``tests/test_sort_kernels.py`` holds them equal to the last bit.
"""

from __future__ import annotations

import numpy as np

_NAN = float("nan")
HEIGHT = 20  #: floats per track column
_kernels: dict | None = None  # compiled on first use


# -- the numpy references ------------------------------------------------------------------------

def predict_reference(T: np.ndarray, q: np.ndarray) -> None:
    """``x' = F x``, ``P' = F P F^T + Q`` block by block on track columns ``T`` (20, N), in place, in
    filterpy's order of sums; a shrinking box's area never goes negative (SORT's rule)."""
    T[6, T[6] + T[2] <= 0] = 0.0
    T[0:4] += T[4:8]
    pv_next = T[12:16] + T[16:20]
    T[8:12] += T[12:16]
    T[8:12] += pv_next
    T[12:16] = pv_next
    T += q


def box_rows_reference(T: np.ndarray) -> np.ndarray:
    """Descriptor box rows ``[x1, y1, z1, x2, y2, z2]`` (6, N) of state columns ``[u, v, s, r]``, in SORT's
    arithmetic; depth unknown (NaN), and every coordinate NaN where ``s r < 0``."""
    s = T[2]
    sr = s * T[3]
    out = np.empty((6, len(s)))
    half = out[2::3]  # the depth rows hold the half width and height until the corners are made
    np.sqrt(np.where(sr >= 0, sr, _NAN), out=half[0])
    np.divide(s, half[0], out=half[1])
    half /= 2.0
    np.subtract(T[:2], half, out=out[:2])
    np.add(T[:2], half, out=out[3:5])
    half.fill(_NAN)
    return out


def iou_rows_reference(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """IoU of every track box with every detection box, both given as coordinate rows ``(4, N)``, ``(4, M)``."""
    from .costs import iou_2d_rows  # noqa: PLC0415

    return iou_2d_rows(tracks, dets)


def measurements_reference(dets: np.ndarray) -> np.ndarray:
    """SORT's ``convert_bbox_to_z`` of descriptor rows (M, 7): ``[u, v, s, r]`` as rows (4, M)."""
    e = dets.T
    z = np.empty((4, len(dets)))
    w, h = z[2], z[3]
    np.subtract(e[3], e[0], out=w)
    np.subtract(e[4], e[1], out=h)
    np.add(e[:2], z[2:] / 2.0, out=z[:2])
    np.divide(w, h, out=h)
    w *= e[4] - e[1]
    return z


def update_reference(T: np.ndarray, rows: np.ndarray, z: np.ndarray, cols: np.ndarray, r: np.ndarray) -> None:
    """The Kalman update of track columns ``rows`` with measurements ``z[:, cols]``, in place: elementwise per
    block, measurement noise ``r`` (4, 1)."""
    G = T[:, rows]
    s = G[8:12] + r
    k_pos, k_vel = G[8:12] / s, G[12:16] / s
    y = z[:, cols] - G[0:4]
    G[0:4] += k_pos * y
    G[4:8] += k_vel * y
    G[16:20] -= k_vel * G[12:16]
    G[12:16] = k_vel * r
    G[8:12] = k_pos * r
    T[:, rows] = G


# -- the compiled kernels ------------------------------------------------------------------------

def predict(T: np.ndarray, q: np.ndarray) -> None:
    """:func:`predict_reference`, compiled."""
    _compiled()["predict"](T, q[:, 0])


def box_rows(T: np.ndarray) -> np.ndarray:
    """:func:`box_rows_reference`, compiled."""
    out = np.empty((6, T.shape[1]))
    _compiled()["box_rows"](T, out)
    return out


def iou_rows(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """:func:`iou_rows_reference`, compiled."""
    out = np.empty((tracks.shape[1], dets.shape[1]))
    _compiled()["iou_rows"](tracks, dets, out)
    return out


def measurements(dets: np.ndarray) -> np.ndarray:
    """:func:`measurements_reference`, compiled."""
    z = np.empty((4, len(dets)))
    _compiled()["measurements"](dets, z)
    return z


def update(T: np.ndarray, rows: np.ndarray, z: np.ndarray, cols: np.ndarray, r: np.ndarray) -> None:
    """:func:`update_reference`, compiled."""
    _compiled()["update"](T, rows, z, cols, r[:, 0])


def _compiled() -> dict:
    global _kernels
    if _kernels is None:
        _kernels = _compile()
    return _kernels


def _compile() -> dict:
    """The kernels: each the reference's arithmetic, one track (or pair) at a time."""
    import numba  # noqa: PLC0415  (a required dependency, imported when first needed)

    jit = numba.njit(cache=True, nogil=True, error_model="numpy")  # x / 0 gives inf or NaN, as in numpy

    @jit
    def predict_k(T, q):  # pragma: no cover  (compiled; the reference is what coverage reads)
        for j in range(T.shape[1]):
            if T[6, j] + T[2, j] <= 0:
                T[6, j] = 0.0
            for i in range(4):
                T[i, j] += T[4 + i, j]
                pv_next = T[12 + i, j] + T[16 + i, j]
                T[8 + i, j] = (T[8 + i, j] + T[12 + i, j]) + pv_next
                T[12 + i, j] = pv_next
            for i in range(T.shape[0]):
                T[i, j] += q[i]

    @jit
    def box_rows_k(T, out):  # pragma: no cover
        for j in range(T.shape[1]):
            s = T[2, j]
            sr = s * T[3, j]
            w = np.sqrt(sr) if sr >= 0 else np.nan
            h = s / w
            w /= 2.0
            h /= 2.0
            out[0, j] = T[0, j] - w
            out[1, j] = T[1, j] - h
            out[3, j] = T[0, j] + w
            out[4, j] = T[1, j] + h
            out[2, j] = np.nan
            out[5, j] = np.nan

    @jit
    def iou_rows_k(t, d, out):  # pragma: no cover
        for a in range(t.shape[1]):
            area_t = (t[2, a] - t[0, a]) * (t[3, a] - t[1, a])
            for b in range(d.shape[1]):
                w = np.minimum(t[2, a], d[2, b]) - np.maximum(t[0, a], d[0, b])
                h = np.minimum(t[3, a], d[3, b]) - np.maximum(t[1, a], d[1, b])
                w = np.maximum(w, 0.0)
                h = np.maximum(h, 0.0)
                inter = w * h
                union = area_t + (d[2, b] - d[0, b]) * (d[3, b] - d[1, b])
                out[a, b] = inter / (union - inter)

    @jit
    def measurements_k(dets, z):  # pragma: no cover
        for j in range(dets.shape[0]):
            w = dets[j, 3] - dets[j, 0]
            h = dets[j, 4] - dets[j, 1]
            z[0, j] = dets[j, 0] + w / 2.0
            z[1, j] = dets[j, 1] + h / 2.0
            z[2, j] = w * (dets[j, 4] - dets[j, 1])
            z[3, j] = w / h

    @jit
    def update_k(T, rows, z, cols, r):  # pragma: no cover
        for n in range(rows.shape[0]):
            j, c = rows[n], cols[n]
            for i in range(4):
                pp, pv = T[8 + i, j], T[12 + i, j]
                s = pp + r[i]
                k_pos, k_vel = pp / s, pv / s
                y = z[i, c] - T[i, j]
                T[i, j] += k_pos * y
                T[4 + i, j] += k_vel * y
                T[16 + i, j] -= k_vel * pv
                T[12 + i, j] = k_vel * r[i]
                T[8 + i, j] = k_pos * r[i]

    return {"predict": predict_k, "box_rows": box_rows_k, "iou_rows": iou_rows_k, "measurements": measurements_k, "update": update_k}
