"""SORT written the way the original runs it: one filterpy ``KalmanFilter`` per track, in a loop.

It is the baseline the batched tracker is timed against, and an independent reference that the
``sort2d`` tracker must reproduce row for row (tests/test_sort_parity.py).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

try:  # as the original SORT: lap's solver when it is installed, else scipy's
    import lap
except ImportError:  # pragma: no cover - depends on the environment
    lap = None


def _max_iou_pairs(iou: np.ndarray, solver: str) -> list[tuple[int, int]]:
    """The original's ``linear_assignment(-iou)``: (detection, track) pairs, detections ascending."""
    if solver == "lap":
        _, col_of_row, row_of_col = lap.lapjv(-iou, extend_cost=True)
        return [(int(row_of_col[c]), int(c)) for c in col_of_row if c >= 0]
    rows, cols = linear_sum_assignment(-iou)
    return list(zip(rows, cols))


def _to_z(b: np.ndarray) -> np.ndarray:
    w, h = b[2] - b[0], b[3] - b[1]
    return np.array([b[0] + w / 2.0, b[1] + h / 2.0, w * h, w / float(h)]).reshape(4, 1)


def _to_box(x: np.ndarray) -> np.ndarray:
    w = np.sqrt(x[2] * x[3])
    h = x[2] / w
    return np.array([x[0] - w / 2.0, x[1] - h / 2.0, x[0] + w / 2.0, x[1] + h / 2.0]).reshape(4)


class FilterpyTrack:
    """One track with its own filter and SORT's counters."""

    def __init__(self, box: np.ndarray, track_id: int) -> None:
        kf = KalmanFilter(dim_x=7, dim_z=4)
        kf.F = np.eye(7) + np.eye(7, k=4)
        kf.H = np.eye(4, 7)
        kf.R = np.diag([1.0, 1.0, 10.0, 10.0])
        kf.P = np.diag([10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4])
        kf.Q = np.diag([1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4])
        kf.x[:4] = _to_z(box)
        self.kf = kf
        self.id = track_id
        self.time_since_update = 0
        self.hits = 0
        self.hit_streak = 0
        self.age = 0

    def predict(self) -> np.ndarray:
        if self.kf.x[6, 0] + self.kf.x[2, 0] <= 0:
            self.kf.x[6, 0] = 0.0
        self.kf.predict()
        self.age += 1
        if self.time_since_update > 0:
            self.hit_streak = 0
        self.time_since_update += 1
        with np.errstate(invalid="ignore"):
            return _to_box(self.kf.x[:, 0])

    def update(self, box: np.ndarray) -> None:
        self.time_since_update = 0
        self.hits += 1
        self.hit_streak += 1
        self.kf.update(_to_z(box))


def _iou(dets: np.ndarray, trks: np.ndarray) -> np.ndarray:
    """Vectorised IoU, detections x tracks, as the original SORT computes it."""
    d, t = dets[:, None, :4], trks[None, :, :4]
    w = np.maximum(0.0, np.minimum(d[..., 2], t[..., 2]) - np.maximum(d[..., 0], t[..., 0]))
    h = np.maximum(0.0, np.minimum(d[..., 3], t[..., 3]) - np.maximum(d[..., 1], t[..., 1]))
    inter = w * h
    return inter / ((d[..., 2] - d[..., 0]) * (d[..., 3] - d[..., 1]) + (t[..., 2] - t[..., 0]) * (t[..., 3] - t[..., 1]) - inter)


class FilterpySort:
    """The per-track SORT loop; ``update`` takes ``(M, 5)`` ``[x1, y1, x2, y2, score]``."""

    def __init__(self, max_age: int = 1, min_hits: int = 3, iou_threshold: float = 0.3, solver: str | None = None) -> None:
        self.max_age, self.min_hits, self.iou_threshold = max_age, min_hits, iou_threshold
        self.solver = solver or ("lap" if lap is not None else "scipy")
        self.tracks: list[FilterpyTrack] = []
        self.frame_count = 0
        self.next_id = 1

    def _match(self, dets: np.ndarray, trks: np.ndarray):
        if len(trks) == 0:
            return [], list(range(len(dets)))
        iou = _iou(dets, trks)
        if min(iou.shape) > 0:
            above = (iou > self.iou_threshold).astype(np.int32)
            if above.sum(1).max() == 1 and above.sum(0).max() == 1:
                pairs = [tuple(p) for p in np.stack(np.where(above), axis=1)]
            else:
                pairs = _max_iou_pairs(iou, self.solver)
        else:
            pairs = []
        assigned = {d for d, _ in pairs}
        unmatched = [d for d in range(len(dets)) if d not in assigned]
        matches = []
        for d, t in pairs:
            if iou[d, t] < self.iou_threshold:
                unmatched.append(d)
            else:
                matches.append((d, t))
        return matches, unmatched

    def update(self, dets: np.ndarray) -> np.ndarray:
        """Returns ``(R, 5)`` rows ``[x1, y1, x2, y2, id]`` in SORT's order (newest track first)."""
        self.frame_count += 1
        preds, keep = [], []
        for trk in self.tracks:
            p = trk.predict()
            if np.all(np.isfinite(p)):
                preds.append(p)
                keep.append(trk)
        self.tracks = keep
        trks = np.array(preds).reshape(-1, 4)
        matches, unmatched = self._match(dets, trks)
        for d, t in matches:
            self.tracks[t].update(dets[d, :4])
        for d in unmatched:
            self.tracks.append(FilterpyTrack(dets[d, :4], self.next_id))
            self.next_id += 1
        out = []
        for trk in reversed(self.tracks):
            if trk.time_since_update < 1 and (trk.hit_streak >= self.min_hits or self.frame_count <= self.min_hits):
                out.append(np.concatenate([_to_box(trk.kf.x[:, 0]), [trk.id]]))
        self.tracks = [t for t in self.tracks if t.time_since_update <= self.max_age]
        return np.array(out).reshape(-1, 5)
