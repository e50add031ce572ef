"""``sort2d``'s per-frame arithmetic as compiled kernels, each beside the numpy reference it equals.

The fused SORT step (``sort_fused``) keeps every track as one column of floats: state ``[u, v, s, r, du,
dv, ds, 0]`` and, per measured component, the covariance blocks position variance, position-velocity and
velocity variance. At MOT15's six boxes a frame its numpy calls cost more than their arithmetic, so each
concept of a frame — predict and the counters' ageing, the predicted boxes, the IoU block, SORT's assignment
bookkeeping (the solver stays ``lap`` / scipy), the measurements and the Kalman update, the report — is one
numba kernel (``cache=True``, compiled on first use) doing the reference's arithmetic in the reference's
order, track by track: ``tests/test_sort_kernels.py`` holds them equal to the last bit.
"""

from __future__ import annotations

import numpy as np

from .assignment import Assignment, sort_solver_pairs
from .assignment import sort_assignment as sort_assignment_reference
from .costs import iou_2d_rows as iou_rows_reference  # IoU of coordinate rows (4, N) x (4, M): the reference as it is
from .kernels import LazyKernels, jit

_NAN = float("nan")
HEIGHT = 20  #: floats per track column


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


def box_rows(T: np.ndarray) -> np.ndarray:
    """:func:`box_rows_reference`, compiled."""
    out = np.empty((6, T.shape[1]))
    _kernels["box_rows"](T, out)
    return out


def iou_rows(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """:func:`iou_rows_reference`, compiled."""
    out = np.empty((tracks.shape[1], dets.shape[1]))
    _kernels["iou_rows"](tracks, dets, out)
    return out


def measurements(dets: np.ndarray) -> np.ndarray:
    """:func:`measurements_reference`, compiled."""
    z = np.empty((4, len(dets)))
    _kernels["measurements"](dets, z)
    return z


def update(T: np.ndarray, rows: np.ndarray, z: np.ndarray, cols: np.ndarray, r: np.ndarray) -> None:
    """:func:`update_reference`, compiled."""
    _kernels["update"](T, rows, z, cols, r[:, 0])


def age(I: np.ndarray) -> None:
    """:func:`age_reference`, compiled."""
    _kernels["age"](I)


def report(I: np.ndarray, B: np.ndarray, rule: bool, min_hits: int, max_age: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`report_reference`, compiled."""
    n = I.shape[1]
    order, confirmations, gone = np.empty(n, np.intp), np.empty(n, np.int64), np.empty(n, np.bool_)
    n_order, n_conf = _kernels["report"](I, B, rule, min_hits, max_age, order, confirmations, gone, np.empty(n, np.bool_))
    return order[:n_order], confirmations[:n_conf], gone


def sort_assignment(iou: np.ndarray, iou_threshold: float) -> Assignment:
    """:func:`tracker.assignment.sort_assignment` (its reference) with its bookkeeping compiled: SORT's
    shortcut test and pairs, and the split of the solver's pairs at the threshold; the solver is the same."""
    n_trk, n_det = iou.shape
    if n_trk == 0 or n_det == 0:
        return sort_assignment_reference(iou, iou_threshold)
    k = _kernels
    det, trk = np.empty(n_det * n_trk, np.intp), np.empty(n_det * n_trk, np.intp)
    free_trk, free_det = np.empty(n_trk, np.intp), np.empty(n_det, np.intp)
    n, nt, nd = k["shortcut"](iou, iou_threshold, det, trk, free_trk, free_det)
    if n > 0:
        return Assignment(trk[:n], det[:n], free_trk[:nt], free_det[:nd])
    det, trk = sort_solver_pairs(-iou.T)
    rows, cols = np.empty(len(det), np.intp), np.empty(len(det), np.intp)
    n, nt, nd = k["split"](np.asarray(det, np.intp), np.asarray(trk, np.intp), iou, iou_threshold, rows, cols, free_trk, free_det)
    return Assignment(rows[:n], cols[:n], free_trk[:nt], free_det[:nd])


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

    @compiled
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
    def shortcut_k(iou, thr, det, trk, free_trk, free_det):  # pragma: no cover
        # SORT's pairs above the threshold, detection-major as np.nonzero(iou.T > thr) gives them; taken as
        # they are when each detection and each track has at most one (else 0 pairs: the solver decides)
        n_trk, n_det = iou.shape
        used_t, used_d = np.zeros(n_trk, np.bool_), np.zeros(n_det, np.bool_)
        n = 0
        for d in range(n_det):
            for t in range(n_trk):
                if iou[t, d] > thr:
                    if used_t[t] or used_d[d]:
                        return 0, 0, 0
                    used_t[t], used_d[d] = True, True
                    det[n], trk[n] = d, t
                    n += 1
        nt = nd = 0
        for i in range(max(n_trk, n_det)):  # the tracks and detections left, ascending
            if i < n_trk and not used_t[i]:
                free_trk[nt], nt = i, nt + 1
            if i < n_det and not used_d[i]:
                free_det[nd], nd = i, nd + 1
        return n, nt, nd

    @compiled
    def split_k(det, trk, iou, thr, rows, cols, free_trk, free_det):  # pragma: no cover
        # the solver's pairs kept when not below the threshold; unmatched: never assigned first, then rejected
        n_trk, n_det = iou.shape
        used_t, used_d = np.zeros(n_trk, np.bool_), np.zeros(n_det, np.bool_)
        for i in range(len(det)):
            used_t[trk[i]], used_d[det[i]] = True, True
        n = nt = nd = 0
        for i in range(max(n_trk, n_det)):  # never assigned first, ascending
            if i < n_trk and not used_t[i]:
                free_trk[nt], nt = i, nt + 1
            if i < n_det and not used_d[i]:
                free_det[nd], nd = i, nd + 1
        for i in range(len(det)):
            if iou[trk[i], det[i]] < thr:
                free_trk[nt], free_det[nd] = trk[i], det[i]
                nt += 1
                nd += 1
            else:
                rows[n], cols[n] = trk[i], det[i]
                n += 1
        return n, nt, nd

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

    return {"age": age_k, "report": report_k, "shortcut": shortcut_k, "split": split_k, "predict": predict_k, "box_rows": box_rows_k, "iou_rows": iou_rows_k, "measurements": measurements_k, "update": update_k}


_kernels = LazyKernels(_compile)
