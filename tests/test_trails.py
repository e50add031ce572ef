"""Trailing trajectories: each live track's points through the window, oldest first, as one strip per track."""

from collections import deque

import numpy as np
import pytest

from sort3d_viz.recording.trails import trails


def _by_track(history, alive, which):
    """The trails one track at a time: its points of ``which`` (1: image feet, 2: 3D centres) with every
    coordinate finite, oldest first, where there are two or more."""
    out = {}
    for tid in sorted(set(alive.tolist())):
        pts = [p for ids, *cols in history for i, p in zip(ids.tolist(), cols[which - 1]) if i == tid and np.isfinite(p).all()]
        if len(pts) >= 2:
            out[tid] = np.array(pts)
    return out


@pytest.mark.parametrize("missing_depth", [0.0, 0.3])
def test_trails_are_each_live_tracks_points_oldest_first(missing_depth):
    rng = np.random.default_rng(1)
    history = deque(maxlen=12)
    for _ in range(12):
        ids = rng.choice(9, size=rng.integers(0, 7), replace=False)
        centres = rng.normal(size=(len(ids), 3))
        centres[rng.random(len(ids)) < missing_depth] = np.nan  # tracks placed without depth in some frames
        history.append((ids, rng.normal(size=(len(ids), 2)), centres))
    alive = np.array([0, 2, 3, 5, 8])
    for (tids, strips), which in zip(trails(history, alive), (1, 2)):
        want = _by_track(history, alive, which)
        assert tids == sorted(want)
        assert strips.lengths.tolist() == [len(want[t]) for t in tids]
        assert np.array_equal(strips.points, np.concatenate([want[t] for t in tids]) if tids else strips.points[:0])
