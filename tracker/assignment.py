"""Hungarian assignment (scipy's ``linear_sum_assignment``) with gating.

Matrices are laid out tracks x detections. Results are index arrays into those rows and columns.

SORT's own association solves with ``lap.lapjv`` when the ``lap`` package is installed and with
scipy otherwise, exactly as the original SORT chooses; the two differ only in which of several
equally good pairings they return (which zero-IoU detection is left over), and that decides the
order in which new track ids are handed out. ``SORT_SOLVER`` says which one is in use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .errors import TrackerInputError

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


from .costs import SPARSE_PAIRS  # above this many pairs, assignment works on the candidate (or allowed) pairs only

try:  # the optional solver the original SORT prefers; same rule: use it when it is installed
    import lap as _lap
except ImportError:  # pragma: no cover - depends on the environment
    _lap = None

#: ``"lap"`` or ``"scipy"``: the solver SORT's association uses here (see the module docstring)
SORT_SOLVER = "lap" if _lap is not None else "scipy"


def sort_solver_pairs(cost: np.ndarray, solver: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost pairs ``(rows, cols)``, rows ascending, by the solver SORT uses (``solver`` overrides it).

    ``lap.lapjv`` is run on the matrix extended to square (``extend_cost``), as the original does.
    """
    if (solver or SORT_SOLVER) == "lap":
        if _lap is None:
            raise TrackerInputError("the lap solver needs the lap package (pip install lap)")
        _, col_of_row, _ = _lap.lapjv(np.ascontiguousarray(cost, dtype=np.float64), extend_cost=True)
        rows = np.flatnonzero(col_of_row >= 0)
        return rows, col_of_row[rows].astype(np.intp)
    return linear_sum_assignment(cost)


def gated_assignment(cost: np.ndarray, allowed: np.ndarray) -> Assignment:
    """Minimum-cost one-to-one matching among the allowed pairs; disallowed pairs never match.

    With many tracks and detections but few allowed pairs, a pair that is its row's and its
    column's only allowed pair is taken directly and the solver runs on the rest alone (see
    :func:`_split_simple`): the same optimum as the whole matrix, for far less work.
    """
    n, m = cost.shape
    if n == 0 or m == 0 or not allowed.any():
        return Assignment(_empty(), _empty(), np.arange(n), np.arange(m))
    if n * m > SPARSE_PAIRS:
        r, c = np.nonzero(allowed)
        if len(r) < n * m // 4:
            simple, trks, dets = _split_simple(n, m, r, c)
            rows, cols = [r[simple]], [c[simple]]
            if len(trks):
                sub_allowed = allowed[np.ix_(trks, dets)]
                a, b = linear_sum_assignment(np.where(sub_allowed, cost[np.ix_(trks, dets)], _FORBIDDEN))
                ok = sub_allowed[a, b]
                rows.append(trks[a[ok]])
                cols.append(dets[b[ok]])
            return _leftovers(np.concatenate(rows), np.concatenate(cols), n, m, sort_by="rows")
    rows, cols = linear_sum_assignment(np.where(allowed, cost, _FORBIDDEN))
    keep = allowed[rows, cols]
    return _leftovers(rows[keep], cols[keep], n, m, sort_by="rows")


def _split_simple(n_rows: int, n_cols: int, r: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs ``(r, c)`` that are alone in their row and their column, and the rows and columns of the rest.

    A lone pair is a connected component by itself, so an optimal assignment always takes it.
    Every other pair joins rows and columns of the rest only, so one solver run on the sub-matrix
    of those rows and columns finds the optimum of each remaining component at once: entries
    between different components are zero (SORT) or forbidden (gated), which no optimum needs
    (exact float ties aside).
    """
    lone = (np.bincount(r, minlength=n_rows)[r] == 1) & (np.bincount(c, minlength=n_cols)[c] == 1)
    return lone, np.unique(r[~lone]), np.unique(c[~lone])


def _leftovers(track_rows: np.ndarray, det_cols: np.ndarray, n_trk: int, n_det: int, sort_by: str) -> Assignment:
    """Pairs sorted by track row or by detection column, with the unmatched rows and columns ascending."""
    order = np.argsort(track_rows if sort_by == "rows" else det_cols, kind="stable")
    track_rows, det_cols = track_rows[order].astype(np.intp), det_cols[order].astype(np.intp)
    free_trk, free_det = np.ones(n_trk, bool), np.ones(n_det, bool)
    free_trk[track_rows] = False
    free_det[det_cols] = False
    return Assignment(track_rows, det_cols, np.flatnonzero(free_trk), np.flatnonzero(free_det))


def sort_assignment(iou: np.ndarray, iou_threshold: float, solver: str | None = None) -> Assignment:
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
    det, trk = np.nonzero(above)
    k = len(det)
    # SORT's shortcut (a.sum(1).max() == 1 and a.sum(0).max() == 1): some pairs above the threshold, at most
    # one per detection and per track; they are taken as they are and none is rejected
    if k and len(set(det.tolist())) == k and len(set(trk.tolist())) == k:
        free_det, free_trk = np.ones(n_det, dtype=bool), np.ones(n_trk, dtype=bool)
        free_det[det] = False
        free_trk[trk] = False
        return Assignment(trk, det, free_trk.nonzero()[0], free_det.nonzero()[0])
    det, trk = sort_solver_pairs(-det_trk, solver)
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
    positive pairs: lone pairs are taken directly and the rest solved together (see
    :func:`_split_simple`). That is SORT's result whenever the optimum is unique (exact float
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
    simple, trks, dets = _split_simple(n_trk, n_det, r, c)
    kept = simple & (v >= iou_threshold)
    keep_r, keep_c = [r[kept]], [c[kept]]
    if len(trks):
        rest = ~simple
        neg = np.zeros((len(dets), len(trks)))  # SORT's -IoU, detections x tracks
        neg[np.searchsorted(dets, c[rest]), np.searchsorted(trks, r[rest])] = -v[rest]
        a, b = linear_sum_assignment(neg)
        ok = -neg[a, b] >= iou_threshold
        keep_r.append(trks[b[ok]])
        keep_c.append(dets[a[ok]])
    return _leftovers(np.concatenate(keep_r), np.concatenate(keep_c), n_trk, n_det, sort_by="cols")
