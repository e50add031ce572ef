"""Hungarian assignment (scipy's ``linear_sum_assignment``) with gating.

Matrices are laid out tracks x detections. Results are index arrays into those rows and columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

#: Cost given to pairs outside the gate so the solver never prefers them.
_FORBIDDEN = 1e9


@dataclass(frozen=True)
class Assignment:
    """Matched ``(track_row, det_col)`` pairs plus what stayed unmatched, in decision order."""

    track_rows: np.ndarray
    det_cols: np.ndarray
    unmatched_tracks: np.ndarray
    unmatched_dets: np.ndarray


def _empty() -> np.ndarray:
    return np.empty(0, dtype=np.intp)


def gated_assignment(cost: np.ndarray, allowed: np.ndarray) -> Assignment:
    """Minimum-cost one-to-one matching among the allowed pairs; disallowed pairs never match."""
    n, m = cost.shape
    if n == 0 or m == 0 or not allowed.any():
        return Assignment(_empty(), _empty(), np.arange(n), np.arange(m))
    rows, cols = linear_sum_assignment(np.where(allowed, cost, _FORBIDDEN))
    keep = allowed[rows, cols]
    rows, cols = rows[keep], cols[keep]
    free_rows, free_cols = np.ones(n, bool), np.ones(m, bool)
    free_rows[rows] = False
    free_cols[cols] = False
    return Assignment(rows, cols, np.flatnonzero(free_rows), np.flatnonzero(free_cols))


def sort_assignment(iou: np.ndarray, iou_threshold: float) -> Assignment:
    """The original SORT association, decision for decision (including its shortcut).

    When every detection and track has at most one partner above the threshold, those pairs are
    taken directly; otherwise the Hungarian solver maximises total IoU and the pairs below the
    threshold are rejected afterwards. Unmatched detections come in SORT's order (never-assigned
    first, then rejected ones), which fixes the order in which new track ids are handed out.
    """
    n_trk, n_det = iou.shape
    if n_trk == 0:
        return Assignment(_empty(), _empty(), _empty(), np.arange(n_det))
    det_trk = iou.T  # SORT works detections x trackers
    if min(det_trk.shape) > 0:
        above = (det_trk > iou_threshold).astype(np.int32)
        if above.sum(1).max() == 1 and above.sum(0).max() == 1:
            pairs = np.stack(np.where(above), axis=1)
        else:
            pairs = np.stack(linear_sum_assignment(-det_trk), axis=1)
    else:
        pairs = np.empty((0, 2), dtype=np.intp)
    assigned_det = np.zeros(n_det, dtype=bool)
    assigned_trk = np.zeros(n_trk, dtype=bool)
    assigned_det[pairs[:, 0]] = True
    assigned_trk[pairs[:, 1]] = True
    low = det_trk[pairs[:, 0], pairs[:, 1]] < iou_threshold
    good = pairs[~low]
    return Assignment(
        track_rows=good[:, 1].astype(np.intp),
        det_cols=good[:, 0].astype(np.intp),
        unmatched_tracks=np.concatenate([np.flatnonzero(~assigned_trk), pairs[low, 1]]).astype(np.intp),
        unmatched_dets=np.concatenate([np.flatnonzero(~assigned_det), pairs[low, 0]]).astype(np.intp),
    )
