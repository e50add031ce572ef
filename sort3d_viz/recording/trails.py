"""Trailing trajectories of the live tracks, grouped into line strips in one vectorised pass."""

from __future__ import annotations

from collections import deque

import numpy as np

from .columns import Strips


def trails(
    history: deque[tuple[np.ndarray, np.ndarray, np.ndarray]], alive: np.ndarray
) -> tuple[tuple[list[int], Strips], tuple[list[int], Strips]]:
    """2D and 3D trails of the ``alive`` ids through ``history`` (per frame: ids, image feet, 3D centres or NaN).

    Each trail runs oldest first and has at least two points.
    """
    if not history:
        return ([], Strips(np.empty((0, 2)), np.empty(0, np.int32))), ([], Strips(np.empty((0, 3)), np.empty(0, np.int32)))
    ids = np.concatenate([h[0] for h in history])
    feet = np.concatenate([h[1] for h in history])
    centres = np.concatenate([h[2] for h in history])
    top = int(max(ids.max(initial=0), alive.max(initial=0))) + 1
    is_alive = np.zeros(top, bool)
    is_alive[alive] = True
    order = np.flatnonzero(is_alive[ids])
    order = order[np.argsort(ids[order], kind="stable")]  # stable: each id's points stay oldest first
    ids, feet, centres = ids[order], feet[order], centres[order]
    with_z = np.isfinite(centres).all(axis=1)
    tids, kept, lengths = _runs(ids)
    flat = (tids, Strips(feet[kept], lengths))
    if with_z.all():  # (every point placed in 3D, the usual case: the same strips)
        return flat, (tids, Strips(centres[kept], lengths))
    return flat, group_runs(ids[with_z], centres[with_z])


def _runs(ids: np.ndarray) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Runs of equal ids in sorted ``ids`` two points long or more: their ids, which points they hold, their lengths."""
    new_id = np.empty(len(ids), bool)
    new_id[:1] = True
    np.not_equal(ids[1:], ids[:-1], out=new_id[1:])
    starts = np.flatnonzero(new_id)
    counts = np.diff(starts, append=len(ids))
    long_enough = counts >= 2
    return ids[starts[long_enough]].tolist(), np.repeat(long_enough, counts), counts[long_enough].astype(np.int32)


def group_runs(ids: np.ndarray, points: np.ndarray) -> tuple[list[int], Strips]:
    """Runs of equal ids in sorted ``ids`` as strips of their ``points`` (runs of two points or more)."""
    tids, kept, lengths = _runs(ids)
    return tids, Strips(points[kept], lengths)


def rows_of(ids: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Positions in ``ids`` of each of ``wanted`` (all present)."""
    order = np.argsort(ids, kind="stable")
    return order[np.searchsorted(ids, wanted, sorter=order)]
