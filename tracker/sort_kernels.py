"""``sort2d``'s per-frame arithmetic as compiled kernels, each beside the numpy reference it equals.

The fused SORT step (``sort_fused``) keeps every track as one column of floats: state ``[u, v, s, r, du,
dv, ds, 0]`` and, per measured component, the covariance blocks position variance, position-velocity and
velocity variance. At MOT15's six boxes a frame its numpy calls cost more than their arithmetic, so each
concept of a frame — predict and the counters' ageing, the predicted boxes, the IoU block, the measurements and
what a match changes (the Kalman update, the counters, the last detection), the covariances, the report — is one
numba kernel (``cache=True``, compiled on first use) doing the reference's arithmetic in the reference's
order, track by track: ``tests/test_sort_kernels.py`` holds them equal to the last bit.
"""

from __future__ import annotations

import numpy as np

from .assignment import Assignment, sort_solver_pairs
from .boxes import IMAGE_BOX
from .assignment import sort_assignment as sort_assignment_reference
from .costs import iou_2d_rows as iou_rows_reference  # IoU of coordinate rows (4, N) x (4, M): the reference as it is
from .kernels import LazyKernels, jit

_NAN = float("nan")
HEIGHT = 20  #: floats per track column
#: a flattened 7x7 covariance gathered from a track column: its entries (positions, both cross terms, velocities)
#: and the column's rows they come from
_COV_AT = np.array([0, 8, 16, 24, 4, 12, 20, 28, 36, 44, 32, 40, 48])
_COV_FROM = np.array([8, 9, 10, 11, 12, 13, 14, 12, 13, 14, 16, 17, 18])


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


def boxes_reference(T: np.ndarray, which: np.ndarray) -> np.ndarray:
    """Descriptor boxes ``(R, 6)`` of the track columns ``which``, in :func:`box_rows_reference`'s arithmetic."""
    return box_rows_reference(T[:, which]).T.copy()


def boxes_finite_reference(boxes: np.ndarray) -> bool:
    """Whether every image coordinate of descriptor boxes ``(N, 6)`` is finite (the depth columns aside)."""
    return bool(np.isfinite(boxes[:, IMAGE_BOX]).all())


def iou_boxes_reference(boxes: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """IoU (N, M) of descriptor boxes ``boxes`` (N, 6) and descriptor rows ``dets`` (M, 7): their image boxes,
    in :func:`tracker.costs.iou_2d_rows`' arithmetic."""
    return iou_rows_reference(boxes[:, IMAGE_BOX].T, dets[:, IMAGE_BOX].T)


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


def matched_reference(T: np.ndarray, I: np.ndarray, D: np.ndarray, rows: np.ndarray, z: np.ndarray, cols: np.ndarray,
                      r: np.ndarray, dets: np.ndarray) -> None:
    """What a match changes, in place: the Kalman update of track columns ``rows`` (:func:`update_reference`), their
    counters (no frame since the update, one more hit and hit-streak frame) and last detections ``D[rows] = dets[cols]``."""
    update_reference(T, rows, z, cols, r)
    I[4, rows] = 0
    I[2:4, rows] += 1
    D[rows] = dets[cols]


def covariances_reference(T: np.ndarray) -> np.ndarray:
    """Full ``(N, 7, 7)`` covariances of track columns ``T``, from their blocks (zero where the blocks couple nothing)."""
    flat = np.zeros((T.shape[1], 49))
    flat[:, _COV_AT] = T[_COV_FROM].T
    return flat.reshape(-1, 7, 7)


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


def age_reference(I: np.ndarray) -> None:
    """SORT's counters at predict, in place on integer columns ``I`` (id, age, hits, hit streak, frames since
    the last update): one frame older, a track missed last frame loses its streak, one more frame since."""
    I[1] += 1
    I[3, I[4] > 0] = 0
    I[4] += 1


def report_reference(I: np.ndarray, B: np.ndarray, rule: bool, min_hits: int,
                     max_age: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SORT's reporting after the update, flags ``B`` (confirmed, reported once) set in place: the rows reported
    (newest first, as SORT returns them), the ids reported for the first time, and the rows past ``max_age``.
    ``rule``: the frame is past the first ``min_hits``, so a reported track also needs its streak."""
    streak, since = I[3], I[4]
    B[0] |= streak >= min_hits
    reported = since < 1
    if rule:
        reported &= streak >= min_hits
    confirmations = I[0, reported & ~B[1]]
    B[1] |= reported
    return reported.nonzero()[0][::-1], confirmations, since > max_age


# -- the compiled kernels ------------------------------------------------------------------------

def predict(T: np.ndarray, q: np.ndarray) -> None:
    """:func:`predict_reference`, compiled."""
    _kernels["predict"](T, q[:, 0])


def boxes(T: np.ndarray, which: np.ndarray) -> np.ndarray:
    """:func:`boxes_reference`, compiled (no gathered copy of the columns)."""
    out = np.empty((len(which), 6))
    _kernels["boxes"](T, which, out)
    return out


def predicted_boxes(T: np.ndarray) -> tuple[np.ndarray, bool]:
    """Every track's descriptor box ``(N, 6)`` (:func:`boxes_reference`) and whether all are finite
    (:func:`boxes_finite_reference`), in one compiled pass."""
    out = np.empty((T.shape[1], 6))
    return out, _kernels["boxes"](T, np.arange(T.shape[1]), out)


def iou_boxes(boxes: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """:func:`iou_boxes_reference`, compiled (the image columns read in place: no gathered copies)."""
    out = np.empty((boxes.shape[0], dets.shape[0]))
    _kernels["iou_boxes"](boxes, dets, out)
    return out


def measurements(dets: np.ndarray) -> np.ndarray:
    """:func:`measurements_reference`, compiled."""
    z = np.empty((4, len(dets)))
    _kernels["measurements"](dets, z)
    return z


def update(T: np.ndarray, rows: np.ndarray, z: np.ndarray, cols: np.ndarray, r: np.ndarray) -> None:
    """:func:`update_reference`, compiled."""
    _kernels["update"](T, rows, z, cols, r[:, 0])


def matched(T: np.ndarray, I: np.ndarray, D: np.ndarray, rows: np.ndarray, z: np.ndarray, cols: np.ndarray,
            r: np.ndarray, dets: np.ndarray) -> None:
    """:func:`matched_reference`, compiled: the update, the counters and the last detections in one pass."""
    _kernels["matched"](T, I, D, rows, z, cols, r[:, 0], dets)


def covariances(T: np.ndarray) -> np.ndarray:
    """:func:`covariances_reference`, compiled."""
    out = np.zeros((T.shape[1], 7, 7))
    _kernels["covariances"](T, out, _COV_AT, _COV_FROM)
    return out


def age(I: np.ndarray) -> None:
    """:func:`age_reference`, compiled."""
    _kernels["age"](I)


def report(I: np.ndarray, B: np.ndarray, rule: bool, min_hits: int, max_age: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`report_reference`, compiled."""
    n = I.shape[1]
    order, confirmations, gone = np.empty(n, np.intp), np.empty(n, np.int64), np.empty(n, np.bool_)
    n_order, n_conf = _kernels["report"](I, B, rule, min_hits, max_age, order, confirmations, gone, np.empty(n, np.bool_))
    return order[:n_order], confirmations[:n_conf], gone


def _compile() -> dict:
    """The kernels: each the reference's arithmetic, one track (or pair) at a time."""
    compiled = jit()

    @compiled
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

    @compiled
    def boxes_k(T, which, out):  # pragma: no cover
        finite = True
        for n in range(which.shape[0]):
            j = which[n]
            s = T[2, j]
            sr = s * T[3, j]
            w = np.sqrt(sr) if sr >= 0 else np.nan
            h = s / w
            w /= 2.0
            h /= 2.0
            out[n, 0] = T[0, j] - w
            out[n, 1] = T[1, j] - h
            out[n, 3] = T[0, j] + w
            out[n, 4] = T[1, j] + h
            out[n, 2] = np.nan
            out[n, 5] = np.nan
            for i in (0, 1, 3, 4):
                finite = finite and np.isfinite(out[n, i])
        return finite

    @compiled
    def iou_boxes_k(t, d, out):  # pragma: no cover
        # iou_rows_reference's arithmetic on descriptor rows: columns 0, 1, 3, 4 of both
        for a in range(t.shape[0]):
            area_t = (t[a, 3] - t[a, 0]) * (t[a, 4] - t[a, 1])
            for b in range(d.shape[0]):
                w = np.minimum(t[a, 3], d[b, 3]) - np.maximum(t[a, 0], d[b, 0])
                h = np.minimum(t[a, 4], d[b, 4]) - np.maximum(t[a, 1], d[b, 1])
                w = np.maximum(w, 0.0)
                h = np.maximum(h, 0.0)
                inter = w * h
                union = area_t + (d[b, 3] - d[b, 0]) * (d[b, 4] - d[b, 1])
                out[a, b] = inter / (union - inter)

    @compiled
    def measurements_k(dets, z):  # pragma: no cover
        for j in range(dets.shape[0]):
            w = dets[j, 3] - dets[j, 0]
            h = dets[j, 4] - dets[j, 1]
            z[0, j] = dets[j, 0] + w / 2.0
            z[1, j] = dets[j, 1] + h / 2.0
            z[2, j] = w * (dets[j, 4] - dets[j, 1])
            z[3, j] = w / h

    @compiled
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

    @compiled
    def matched_k(T, I, D, rows, z, cols, r, dets):  # pragma: no cover
        update_k(T, rows, z, cols, r)
        for n in range(rows.shape[0]):
            j, c = rows[n], cols[n]
            I[4, j] = 0
            I[2, j] += 1
            I[3, j] += 1
            for i in range(D.shape[1]):
                D[j, i] = dets[c, i]

    @compiled
    def covariances_k(T, out, at, source):  # pragma: no cover
        for j in range(T.shape[1]):
            for k in range(at.shape[0]):
                out[j, at[k] // 7, at[k] % 7] = T[source[k], j]

    @compiled
    def age_k(I):  # pragma: no cover
        for j in range(I.shape[1]):
            I[1, j] += 1
            if I[4, j] > 0:
                I[3, j] = 0
            I[4, j] += 1

    @compiled
    def report_k(I, B, rule, min_hits, max_age, order, confirmations, gone, reported):  # pragma: no cover
        n = I.shape[1]
        n_order = n_conf = 0
        for j in range(n):
            if I[3, j] >= min_hits:
                B[0, j] = True
            reported[j] = I[4, j] < 1 and (not rule or I[3, j] >= min_hits)
            if reported[j] and not B[1, j]:
                confirmations[n_conf] = I[0, j]
                n_conf += 1
            if reported[j]:
                B[1, j] = True
            gone[j] = I[4, j] > max_age
        for j in range(n - 1, -1, -1):  # newest first
            if reported[j]:
                order[n_order] = j
                n_order += 1
        return n_order, n_conf

    return {"age": age_k, "report": report_k, "predict": predict_k, "boxes": boxes_k, "iou_boxes": iou_boxes_k, "measurements": measurements_k, "update": update_k, "matched": matched_k, "covariances": covariances_k}


_kernels = LazyKernels(_compile)
