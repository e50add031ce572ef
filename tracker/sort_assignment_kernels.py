"""SORT's assignment bookkeeping compiled, beside its reference ``tracker.assignment.sort_assignment``.

The original SORT takes the pairs above the IoU threshold directly when no track and no detection has two,
and else runs the solver and drops its pairs below the threshold. Both sides of that — the shortcut's test and
pairs, and the split of the solver's pairs — are kernels here; the solver stays ``lap`` / scipy.
``tests/test_sort_kernels.py`` holds them to the reference on both paths.
"""

from __future__ import annotations

import numpy as np

from .assignment import Assignment, sort_solver_pairs
from .assignment import sort_assignment as sort_assignment_reference
from .kernels import LazyKernels, jit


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
    """The kernels: the reference's bookkeeping, one pair at a time."""
    compiled = jit()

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

    return {"shortcut": shortcut_k, "split": split_k}


_kernels = LazyKernels(_compile)
