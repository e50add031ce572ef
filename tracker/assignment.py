"""Hungarian assignment (scipy's ``linear_sum_assignment``) with gating.

Matrices are laid out tracks x detections. Results are index arrays into those rows and columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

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


#: above this many pairs, assignment is solved per connected component of the candidate pairs
SPARSE_PAIRS = 20_000


def gated_assignment(cost: np.ndarray, allowed: np.ndarray) -> Assignment:
    """Minimum-cost one-to-one matching among the allowed pairs; disallowed pairs never match.

    With many tracks and detections but few allowed pairs, each connected component of the
    allowed pairs is solved on its own: the same optimum as the whole matrix, for far less work.
    """
    n, m = cost.shape
    if n == 0 or m == 0 or not allowed.any():
        return Assignment(_empty(), _empty(), np.arange(n), np.arange(m))
    if n * m > SPARSE_PAIRS:
        r, c = np.nonzero(allowed)
        if len(r) < n * m // 4:
            simple, blocks = _components(n, m, r, c)
            rows, cols = [r[simple]], [c[simple]]
            for trks, dets, _ in blocks:
                sub_allowed = allowed[np.ix_(trks, dets)]
                a, b = linear_sum_assignment(np.where(sub_allowed, cost[np.ix_(trks, dets)], _FORBIDDEN))
                ok = sub_allowed[a, b]
                rows.append(trks[a[ok]])
                cols.append(dets[b[ok]])
            return _leftovers(np.concatenate(rows), np.concatenate(cols), n, m, sort_by="rows")
    rows, cols = linear_sum_assignment(np.where(allowed, cost, _FORBIDDEN))
    keep = allowed[rows, cols]
    rows, cols = rows[keep], cols[keep]  # the solver returns rows in ascending order
    free_rows, free_cols = np.ones(n, bool), np.ones(m, bool)
    free_rows[rows] = False
    free_cols[cols] = False
    return Assignment(rows, cols, np.flatnonzero(free_rows), np.flatnonzero(free_cols))


def _components(
    n_rows: int, n_cols: int, r: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """Split the bipartite graph of pairs ``(r, c)`` into its connected components.

    Returns a mask of the pairs that are a component on their own (one row, one column) and, for
    every larger component, its sorted rows, sorted columns and the indices of its pairs.
    """
    graph = coo_matrix((np.ones(len(r)), (r, n_rows + c)), shape=(n_rows + n_cols, n_rows + n_cols))
    n_comp, label = connected_components(graph, directed=False)
    row_label, col_label = label[:n_rows], label[n_rows:]
    edge_label = row_label[r]
    simple = (np.bincount(row_label, minlength=n_comp)[edge_label] == 1) & (
        np.bincount(col_label, minlength=n_comp)[edge_label] == 1
    )
    hard = np.flatnonzero(~simple)
    hard = hard[np.argsort(edge_label[hard], kind="stable")]
    groups = np.split(hard, np.flatnonzero(np.diff(edge_label[hard])) + 1) if len(hard) else []
    return simple, [(np.unique(r[g]), np.unique(c[g]), g) for g in groups]


def _leftovers(track_rows: np.ndarray, det_cols: np.ndarray, n_trk: int, n_det: int, sort_by: str) -> Assignment:
    """Pairs sorted by track row or by detection column, with the unmatched rows and columns ascending."""
    order = np.argsort(track_rows if sort_by == "rows" else det_cols, kind="stable")
    track_rows, det_cols = track_rows[order].astype(np.intp), det_cols[order].astype(np.intp)
    free_trk, free_det = np.ones(n_trk, bool), np.ones(n_det, bool)
    free_trk[track_rows] = False
    free_det[det_cols] = False
    return Assignment(track_rows, det_cols, np.flatnonzero(free_trk), np.flatnonzero(free_det))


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
    if n_det == 0:
        return Assignment(_empty(), _empty(), np.arange(n_trk), _empty())
    det_trk = iou.T  # SORT works detections x trackers
    above = det_trk > iou_threshold
    if above.sum(1).max() == 1 and above.sum(0).max() == 1:
        det, trk = np.nonzero(above)
    else:
        det, trk = linear_sum_assignment(-det_trk)
    low = det_trk[det, trk] < iou_threshold
    assigned_det = np.zeros(n_det, dtype=bool)
    assigned_trk = np.zeros(n_trk, dtype=bool)
    assigned_det[det] = True
    assigned_trk[trk] = True
    good = ~low
    return Assignment(
        track_rows=trk[good].astype(np.intp),
        det_cols=det[good].astype(np.intp),
        unmatched_tracks=np.concatenate([np.flatnonzero(~assigned_trk), trk[low]]).astype(np.intp),
        unmatched_dets=np.concatenate([np.flatnonzero(~assigned_det), det[low]]).astype(np.intp),
    )


def sparse_sort_assignment(
    shape: tuple[int, int], rows: np.ndarray, cols: np.ndarray, values: np.ndarray, iou_threshold: float
) -> Assignment | None:
    """:func:`sort_assignment` from the only pairs whose IoU can be non-zero, or ``None`` where that is not exact.

    The shortcut only looks at pairs above the threshold. For the solver, an optimal assignment of
    the whole matrix restricted to its positive entries is a maximum-IoU matching of the graph of
    positive pairs, so each connected component of that graph is solved on its own (most are one
    track and one detection). That is SORT's result whenever the optimum is unique (exact float
    ties aside). The leftover order is SORT's only when every detection gets assigned, that is with
    no more detections than tracks; otherwise the dense solver decides which stay out, so ``None``.
    """
    n_trk, n_det = shape
    if n_trk == 0 or n_det == 0:
        return None
    above = values > iou_threshold
    per_trk = np.bincount(rows[above], minlength=n_trk)
    per_det = np.bincount(cols[above], minlength=n_det)
    if per_trk.max() == 1 and per_det.max() == 1:
        return _leftovers(rows[above], cols[above], n_trk, n_det, sort_by="cols")
    if n_det > n_trk:
        return None
    positive = values > 0
    r, c, v = rows[positive], cols[positive], values[positive]
    simple, blocks = _components(n_trk, n_det, r, c)
    kept = simple & (v >= iou_threshold)
    keep_r, keep_c = [r[kept]], [c[kept]]
    for trks, dets, edges in blocks:
        neg = np.zeros((len(dets), len(trks)))  # SORT's -IoU, detections x tracks
        neg[np.searchsorted(dets, c[edges]), np.searchsorted(trks, r[edges])] = -v[edges]
        a, b = linear_sum_assignment(neg)
        ok = -neg[a, b] >= iou_threshold
        keep_r.append(trks[b[ok]])
        keep_c.append(dets[a[ok]])
    return _leftovers(np.concatenate(keep_r), np.concatenate(keep_c), n_trk, n_det, sort_by="cols")
