"""How the image moved, read off the tracks themselves when nothing else says (no frames, no ``gmc.txt``).

A moving camera shifts every person in the image by about the same amount, which no track's own
velocity predicts. So: pair each recently matched track's predicted box with the confident detections
near it, let each pair propose that common shift, keep the shift most tracks agree with (RANSAC with
one pair per hypothesis), and fit scale and shift to the pairs that agree (least squares). The result is
the residual image motion of this frame relative to the predictions, in the ``(2, 3)`` affine form a
frame-based estimate (GMC) has, so the tracker compensates with it the same way (the ground warp
included). When the predictions fit about as well as any shift does (a still camera, a steady pan the
velocities carry, a shift within the tolerance) there is no estimate: a few people turning together must
not move everyone. Dancers moving in unison look like a camera pan; frames or ``gmc.txt`` tell them apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrackMotionConfig:
    """How the shift is looked for and when it is believed."""

    #: a pair may propose a shift of at most this many predicted box heights
    max_shift: float = 1.0
    #: a pair's detection may be at most this many times taller or shorter than the track's box
    max_height_ratio: float = 1.3
    #: a track agrees with a shift when one of its pairs lies within this many of its box heights of it
    tolerance: float = 0.1
    #: at least this many tracks must agree with a shift ...
    min_support: int = 3
    #: ... at least this many more than agree with no shift at all (a few walkers who turned together are not
    #: the camera) ...
    margin: int = 3
    #: ... and at least this share of the tracks that have a detection near them
    min_fraction: float = 0.5


def _candidate_pairs(cp: np.ndarray, hp: np.ndarray, cd: np.ndarray, hd: np.ndarray,
                     config: TrackMotionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Track and detection indices of the pairs that may be the same person after a shift, from the predicted
    boxes' centres ``cp`` and heights ``hp`` and the detections' ``cd`` and ``hd``."""
    shift = np.hypot(*(cd[None, :, :] - cp[:, None, :]).transpose(2, 0, 1)) / hp[:, None]
    ratio = hd[None, :] / hp[:, None]
    near = (shift <= config.max_shift) & (ratio <= config.max_height_ratio) & (ratio >= 1.0 / config.max_height_ratio)
    return np.nonzero(near)


def support(shifts: np.ndarray, tracks: np.ndarray, pair_shift: np.ndarray, heights: np.ndarray, tolerance: float) -> np.ndarray:
    """For each hypothesis in ``shifts`` (K, 2): how many distinct tracks have a pair within tolerance of it."""
    off = np.hypot(*(pair_shift[None, :, :] - shifts[:, None, :]).transpose(2, 0, 1))  # (K, P)
    agree = off <= tolerance * heights[None, :]
    n = int(tracks.max()) + 1 if len(tracks) else 0
    per_track = np.zeros((len(shifts), n), bool)
    k, p = np.nonzero(agree)
    per_track[k, tracks[p]] = True
    return per_track.sum(axis=1)


def image_motion_from_tracks(pred: np.ndarray, dets: np.ndarray,
                             config: TrackMotionConfig = TrackMotionConfig()) -> tuple[np.ndarray | None, int]:
    """The ``(2, 3)`` affine ``[[s, 0, tx], [0, s, ty]]`` that carries predicted boxes ``pred`` (N, 4) onto the
    detections ``dets`` (M, 4) most of them meet, and how many tracks agree with it; None when no shift
    beats the predictions as they are."""
    if len(pred) < config.min_support or len(dets) < config.min_support:
        return None, 0
    cp, cd = box_centres(pred), box_centres(dets)
    h, hd = pred[:, 3] - pred[:, 1], dets[:, 3] - dets[:, 1]
    ti, dj = _candidate_pairs(cp, h, cd, hd, config)
    if len(ti) == 0:
        return None, 0
    pair_shift = cd[dj] - cp[ti]
    hyps = np.vstack([np.zeros((1, 2)), pair_shift])  # the first: no shift
    votes = support(hyps, ti, pair_shift, h[ti], config.tolerance)
    best = int(np.argmax(votes[1:])) + 1
    if (votes[best] < config.min_support or votes[best] < votes[0] + config.margin
            or votes[best] < config.min_fraction * len(np.unique(ti))):
        return None, int(votes[0])
    # The pairs that agree with the best shift, the closest one per track, fix scale and shift together.
    use = _agreeing(ti, pair_shift - hyps[best], h[ti], config.tolerance)
    ca, cb, ha, hb = cp[ti[use]], cd[dj[use]], h[ti[use]], hd[dj[use]]
    k = len(use)
    design = np.zeros((3 * k, 3))
    design[:k, 0], design[:k, 1] = ca[:, 0], 1.0
    design[k:2 * k, 0], design[k:2 * k, 2] = ca[:, 1], 1.0
    design[2 * k:, 0] = ha
    target = np.concatenate([cb[:, 0], cb[:, 1], hb])
    (s, tx, ty), *_ = np.linalg.lstsq(design, target, rcond=None)
    return np.array([[s, 0.0, tx], [0.0, s, ty]]), int(votes[best])


def _agreeing(tracks: np.ndarray, off: np.ndarray, heights: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the pairs whose offset ``off`` (P, 2) from a hypothesis is within tolerance, the closest per track."""
    dist = np.hypot(*off.T) / heights
    order = np.lexsort((dist, tracks))
    first = np.ones(len(order), bool)
    first[1:] = tracks[order][1:] != tracks[order][:-1]
    return order[first & (dist[order] <= tolerance)]


def box_centres(boxes: np.ndarray) -> np.ndarray:
    """Centres ``(N, 2)`` of image boxes ``[x1, y1, x2, y2]``."""
    return np.column_stack([(boxes[:, 0] + boxes[:, 2]) / 2.0, (boxes[:, 1] + boxes[:, 3]) / 2.0])
