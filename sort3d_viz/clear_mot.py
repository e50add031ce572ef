"""Online CLEAR-MOT matching of tracks to ground truth, frame by frame, with identity switches.

Same rule as TrackEval's CLEAR metric: a ground-truth person keeps the track it was matched to
in the previous frame when IoU still reaches the threshold (a 1000x bonus in the assignment),
otherwise the Hungarian solver matches by IoU; a switch is counted when a person is matched to
a different track than the last one it was matched to. A fragmentation is a tracked stretch of
a person after their first (TrackEval's ``Frag``): a person is "previously tracked" only when
matched in the last frame that had both people and tracks. Frames without people or without
tracks leave that state alone, as TrackEval's loop does. Tracks are matched as the results file
writes them (``sources.results.as_written``), so the counts equal ``sort3d-viz eval`` on that file.
Parity is tested against TrackEval.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from tracker.costs import iou_2d

_EPS = np.finfo(float).eps


def iou_matches(a: np.ndarray, b: np.ndarray, threshold: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one pairs of boxes ``a`` and ``b`` (``[x1, y1, x2, y2]``) by IoU, Hungarian, each at least
    ``threshold`` — TrackEval's preprocessing matching. Returns row and column indices."""
    if not len(a) or not len(b):
        return np.empty(0, np.intp), np.empty(0, np.intp)
    score = iou_2d(np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4))
    score[score < threshold - _EPS] = 0.0
    rows, cols = linear_sum_assignment(-score)
    ok = score[rows, cols] > _EPS
    return rows[ok], cols[ok]


def distractor_tracks(track_boxes: np.ndarray, annotated_boxes: np.ndarray, distractor: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Which tracked boxes TrackEval's MOT17 preprocessing removes: those its IoU matching pairs with an
    annotated distractor (a static person, a reflection, ...)."""
    drop = np.zeros(len(track_boxes), bool)
    if not np.any(distractor):
        return drop
    rows, cols = iou_matches(annotated_boxes, track_boxes, threshold)
    drop[cols[np.asarray(distractor, bool)[rows]]] = True
    return drop


@dataclass(frozen=True)
class IdSwitch:
    frame: int
    gt_id: int
    old_track: int
    new_track: int


@dataclass(frozen=True)
class FrameMatch:
    """Ground-truth to track pairs of one frame."""

    frame: int
    gt_ids: np.ndarray
    track_ids: np.ndarray
    ious: np.ndarray
    switches: tuple[IdSwitch, ...]
    #: people whose tracked stretch began this frame after an earlier one (TrackEval's fragmentations)
    fragmented: tuple[int, ...] = ()


@dataclass
class IdentityMatcher:
    """Feeds on (gt, tracks) frame after frame; accumulates matches and identity switches."""

    threshold: float = 0.5
    switches: list[IdSwitch] = field(default_factory=list)
    _last_track: dict[int, int] = field(default_factory=dict)  # gt id -> last matched track
    _prev_frame: dict[int, int] = field(default_factory=dict)  # gt id -> track matched in the previous frame
    matches: int = 0
    gt_total: int = 0
    fragmentations: list[tuple[int, int]] = field(default_factory=list)  #: (frame, gt id)
    _stretches: dict[int, int] = field(default_factory=dict)  # gt id -> tracked stretches so far

    def update(self, frame: int, gt_ids: np.ndarray, gt_boxes: np.ndarray, track_ids: np.ndarray, track_boxes: np.ndarray) -> FrameMatch:
        gt_ids = np.asarray(gt_ids, np.int64)
        track_ids = np.asarray(track_ids, np.int64)
        self.gt_total += len(gt_ids)
        if len(gt_ids) == 0 or len(track_ids) == 0:  # TrackEval skips such frames, keeping the last state
            return FrameMatch(frame, np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), ())
        sim = iou_2d(np.asarray(gt_boxes, float).reshape(-1, 4), np.asarray(track_boxes, float).reshape(-1, 4))
        prev = np.array([self._prev_frame.get(int(g), -(10**12)) for g in gt_ids])
        score = 1000.0 * (track_ids[None, :] == prev[:, None]) + sim
        score[sim < self.threshold - _EPS] = 0.0
        rows, cols = linear_sum_assignment(-score)
        ok = score[rows, cols] > _EPS
        rows, cols = rows[ok], cols[ok]
        switches = []
        for r, c in zip(rows, cols):
            g, t = int(gt_ids[r]), int(track_ids[c])
            last = self._last_track.get(g)
            if last is not None and last != t:
                switches.append(IdSwitch(frame, g, last, t))
            self._last_track[g] = t
        now = {int(gt_ids[r]): int(track_ids[c]) for r, c in zip(rows, cols)}
        fragmented = []
        for g in now:
            if g not in self._prev_frame:  # a tracked stretch begins
                self._stretches[g] = self._stretches.get(g, 0) + 1
                if self._stretches[g] > 1:
                    fragmented.append(g)
        self._prev_frame = now
        self.switches += switches
        self.fragmentations += [(frame, g) for g in fragmented]
        self.matches += len(rows)
        return FrameMatch(frame, gt_ids[rows], track_ids[cols], sim[rows, cols], tuple(switches), tuple(fragmented))
