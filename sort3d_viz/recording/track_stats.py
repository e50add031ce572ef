"""Each track's history as time series, for the track inspector: speed, how far into its gate its match
fell, the matched detection's score, depth, how uncertain its position is, whether it coasted, and (with
motion modes) how likely it was manoeuvring — the per-track side of the tracker's adaptive motion noise.

Gathered from the tracker's records frame by frame and sent once per track, when it ends (or the lane
closes): one chunk per track for its whole life, where series sent every batch would cost a chunk per
track per batch (a tenth of PETS09's recording, as the tracks' documents once did).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tracker import StepRecord
from tracker.boxes import image_centres
from tracker.costs import mahalanobis_logdet

#: where the histories live (under the lane's folder in comparison runs): ``track_stats/<id>``
TRACK_STATS = "track_stats"


#: the plotted series of one track, in its rows' order (positions in metres where the tracker places people in
#: metres, else in pixels); named in the blueprint's inspector view, which saves a static chunk per track
SERIES_NAMES = ["speed (m/s; px/s in 2D)", "gate d² of the match (1 = its edge)", "detection score", "depth (m)",
                "position σ (m; px in 2D)", "coasting (1 = unmatched)", "manoeuvre probability (motion modes)"]


#: one colour per series, the same for every track (speed, gate, score, depth, σ, coasting, manoeuvre)
HISTORY_COLOURS = [(80, 170, 255), (255, 90, 90), (240, 200, 60), (150, 110, 255), (90, 220, 160), (170, 170, 170), (255, 140, 220)]


#: each series is kept to a binary fraction of its unit (1/32 m/s, 1/64 of the gate, 1/256 of a score, 1/32 m,
#: 1/64 m of σ, 1/256 of a probability), far finer than it is read: floats with their low mantissa bits zero took
#: 30 % less of PETS09's file
HISTORY_STEPS = np.array([32.0, 64.0, 256.0, 32.0, 64.0, 1.0, 256.0])


@dataclass
class _History:
    frames: list[int] = field(default_factory=list)
    rows: list[np.ndarray] = field(default_factory=list)
    last: tuple[int, np.ndarray] | None = None  #: (frame, position) of the latest frame, for its speed
    reported: bool = False  #: ever reported (a tentative track that never was has its life document only)


class TrackHistories:
    """Per-track figures of every frame a track was predicted; ``add`` hands over those of the tracks that ended."""

    def __init__(self, fps: float) -> None:
        self.fps = fps if fps > 0 else 30.0
        self.metric: bool | None = None  #: whether positions are in metres (known from the first record)
        self._open: dict[int, _History] = {}

    def add(self, record: StepRecord, camera_to_world: np.ndarray | None = None) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """One frame's figures for each predicted track; returns ``(id, frames, rows)`` of the tracks that ended here.
        With the moving camera's pose, speeds are over the ground, not relative to the camera."""
        ids = record.predicted_ids
        if len(ids):
            if self.metric is None:  # (decided on the first frame with tracks: before it a tracker may say nothing)
                self.metric = record.predicted_points is not None
            at = _index_of(ids, record.output_ids)  # predicted row -> its reported row (or -1)
            reported = (at >= 0).tolist()
            rows = self._rows(record, at)
            histories = [self._open.setdefault(tid, _History()) for tid in ids.tolist()]
            positions = self._positions(record, self.metric, at)
            if camera_to_world is not None and self.metric:
                positions = positions @ camera_to_world[:3, :3].T + camera_to_world[:3, 3]
            placed = np.isfinite(positions).all(axis=1)
            last = [h.last for h in histories]
            before = np.array([np.nan if p is None else p[0] for p in last])
            went = np.array([positions[k] * np.nan if p is None else p[1] for k, p in enumerate(last)]).reshape(positions.shape)
            rows[:, 0] = np.linalg.norm(positions - went, axis=1) * self.fps / np.maximum(record.frame - before, 1)  # (NaN: first seen)
            for h, row, pos, ok, out in zip(histories, rows, positions, placed.tolist(), reported):
                h.reported |= out
                if ok:
                    h.last = (record.frame, pos)
                h.frames.append(record.frame)
                h.rows.append(row)
        return self._take([d.track_id for d in record.deaths])

    def rest(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """The tracks still open (the run ended, or was cut short)."""
        return self._take(list(self._open))

    def _take(self, ids: list[int]) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """``(id, frames, rows)`` of each of ``ids`` that was ever reported, each value kept to ``HISTORY_STEPS``; all of
        them are forgotten."""
        out = []
        for tid in ids:
            h = self._open.pop(tid, None)
            if h is not None and h.reported:
                rows = np.array(h.rows, float).reshape(-1, len(SERIES_NAMES))
                out.append((tid, np.array(h.frames, np.int64), np.round(rows * HISTORY_STEPS) / HISTORY_STEPS))
        return out

    @staticmethod
    def _positions(record: StepRecord, metric: bool, at: np.ndarray) -> np.ndarray:
        """Where each predicted track stands after this frame: its reported point (or box centre), else its prediction
        (``at``: each predicted row's reported row, or -1)."""
        ids = record.predicted_ids
        if metric and record.predicted_points is None:
            return np.full((len(ids), 3), np.nan)
        if metric:
            pos = record.predicted_points.copy()
            if record.output_points is not None and len(record.output_ids):
                pos[at >= 0] = record.output_points[at[at >= 0]]
            return pos
        pos = image_centres(record.predicted_boxes)
        if len(record.output_ids):
            pos[at >= 0] = image_centres(record.output_boxes[at[at >= 0]])
        return pos

    @staticmethod
    def _rows(record: StepRecord, at: np.ndarray) -> np.ndarray:
        """``(N, 7)`` rows: speed (filled in by ``add``), gate d², score, depth, position σ, coasting, manoeuvre probability
        (``at``: each predicted row's reported row, or -1)."""
        ids, n = record.predicted_ids, len(record.predicted_ids)
        rows = np.full((n, len(SERIES_NAMES)), np.nan)
        modes = record.predicted_mode_probabilities
        if modes is not None and modes.shape[0] == n and modes.shape[1] > 1:
            rows[:, 6] = modes[:, -1]  # the noisiest mode's (``NoiseModes.two``: steady, manoeuvring)
        matched = _index_of(ids, record.matched_track_ids)  # predicted row -> its match (or -1)
        rows[:, 5] = (matched < 0).astype(float)
        if len(record.output_ids) and len(record.output_scores) == len(record.output_ids):
            on = (at >= 0) & (matched >= 0)  # reported and matched: the score of the detection it took
            rows[on, 2] = record.output_scores[at[on]]
        depth = (record.predicted_boxes[:, 2] + record.predicted_boxes[:, 5]) / 2
        rows[:, 3] = depth
        if record.predicted_point_covariances is not None:
            rows[:, 4] = np.sqrt(np.linalg.eigvalsh(record.predicted_point_covariances)[:, -1].clip(0))
        elif n and len(record.position_axes) >= 2 and record.predicted_covariances.shape[1:] and \
                max(record.position_axes[:2]) < record.predicted_covariances.shape[-1]:  # (a peer's record may hold none)
            ax = list(record.position_axes[:2])
            rows[:, 4] = np.sqrt(np.linalg.eigvalsh(record.predicted_covariances[:, ax][:, :, ax])[:, -1].clip(0))
        gates, dets, pred = record.gate_covariances, record.detection_points, record.predicted_points
        if gates is not None and dets is not None and pred is not None and len(record.matched_track_ids):
            r = np.flatnonzero(matched >= 0)
            d = record.matched_det_indices[matched[r]]
            G = gates[np.ix_(r, [0, 2], [0, 2])]  # seen from above: camera X and Z
            delta = (dets[d] - pred[r])[:, [0, 2]]
            good = np.isfinite(G).all(axis=(1, 2)) & np.isfinite(delta).all(axis=1)
            good[good] = np.linalg.det(G[good]) > 0  # (an empty gate has none)
            rows[r[good], 1] = mahalanobis_logdet(delta[good], G[good])[0]
        return rows


def _index_of(ids: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """For each of ``ids``, its position in ``wanted`` (-1 where absent)."""
    out = np.full(len(ids), -1, np.int64)
    if len(wanted) and len(ids):
        order = np.argsort(wanted, kind="stable")
        pos = np.searchsorted(wanted[order], ids)
        pos = np.clip(pos, 0, len(wanted) - 1)
        hit = wanted[order][pos] == ids
        out[hit] = order[pos[hit]]
    return out
