"""Which of a frame's ids (or indices) are among others: ``np.isin`` for the few dozen a frame holds.

``np.isin`` sorts both sides, about 50 us a call at a frame's sizes, and the recording asks it several
times a frame; comparing every pair is a few microseconds there. Past ``PAIRWISE_LIMIT`` pairs it is
``np.isin`` itself.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

PAIRWISE_LIMIT = 20_000  #: above this many pairs, sorting (``np.isin``) is cheaper than comparing every pair


def among(values: np.ndarray | Sequence[int], pool: np.ndarray | Sequence[int]) -> np.ndarray:
    """``np.isin(values, pool)`` for 1-D integer arrays: a boolean per value."""
    values, pool = np.asarray(values), np.asarray(pool)
    if values.size * pool.size > PAIRWISE_LIMIT:
        return np.isin(values, pool)
    return (values[:, None] == pool[None, :]).any(axis=1)
