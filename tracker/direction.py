"""OC-SORT's velocity direction consistency: a pair is cheaper when the detection lies where the track was heading.

A track's heading is measured from its own detections, not from its filter: the direction from the
detection ``HISTORY`` observations back to its last one. A candidate detection's direction is taken
over the same span, from the track's observation ``HISTORY - 1`` back. Two directions that agree earn a
pair up to half a unit, two that oppose cost it as much (``(pi/2 - angle) / pi``, OC-SORT's term), scaled
by the detection's score. Directions are over several frames so that one jittery box does not turn a
heading; and being observed, they stay right through the coasting that leaves a filter's velocity stale.

``consistency`` is a numba kernel (compiled on first use, cached on disk) doing ``consistency_reference``'s
arithmetic pair by pair: at a frame's few dozen pairs the reference's numpy calls were the cost
(``tests/test_direction.py`` holds the two equal).
"""

from __future__ import annotations

import numpy as np

from .boxes import moved_points
from .kernels import LazyKernels, jit, use_reference

HISTORY = 3  #: observations back that a heading spans (OC-SORT's ``delta_t``)
#: the centres of each track's observations before its last, newest first: what it keeps to know its heading
NAMES = tuple(f"centre_{k}_{axis}" for k in range(1, HISTORY + 1) for axis in "uv")


def remembered(history: np.ndarray, last_centres: np.ndarray) -> np.ndarray:
    """The history ``(n, 2 HISTORY)`` of matched tracks once their last observation (``(n, 2)``) becomes the one before."""
    return np.concatenate([last_centres, history[:, :-2]], axis=1)


def moved_history(history: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """The remembered centres ``(n, 2 HISTORY)`` moved by an image motion ``(2, 3)`` (unknown ones stay NaN)."""
    return moved_points(history.reshape(len(history), -1, 2), motion).reshape(history.shape)


def _oldest(history: np.ndarray, last_centres: np.ndarray, span: int) -> np.ndarray:
    """Each track's observation ``span`` back (``span`` = 0 is the last), or the oldest it has if fewer."""
    points = np.concatenate([last_centres, history], axis=1).reshape(len(history), HISTORY + 1, 2)
    out = points[:, 0].copy()
    for k in range(1, span + 1):
        known = np.isfinite(points[:, k]).all(axis=1)
        out[known] = points[known, k]
    return out


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / (np.linalg.norm(vectors, axis=-1, keepdims=True) + 1e-6)


def consistency(history: np.ndarray, last_centres: np.ndarray, det_centres: np.ndarray, sure_motion: np.ndarray | None = None) -> np.ndarray:
    """``(N, M)`` in ``[-0.5, 0.5]``: how well each detection's direction from a track agrees with its heading.

    Zero for a track with a single observation (no heading yet). With ``sure_motion`` (N,), pixels: a heading
    over a shorter way than that counts in proportion (a person standing still has no heading, only box jitter).
    Compiled: :func:`consistency_reference`'s arithmetic.
    """
    if use_reference():
        return consistency_reference(history, last_centres, det_centres, sure_motion)
    out = np.empty((len(history), len(det_centres)))
    sure = np.empty(0) if sure_motion is None else np.ascontiguousarray(sure_motion, dtype=float)
    _kernels["consistency"](np.ascontiguousarray(history, dtype=float), np.ascontiguousarray(last_centres, dtype=float),
            np.ascontiguousarray(det_centres, dtype=float), sure, sure_motion is not None, out)
    return out


def consistency_reference(history: np.ndarray, last_centres: np.ndarray, det_centres: np.ndarray,
                          sure_motion: np.ndarray | None = None) -> np.ndarray:
    """:func:`consistency` in batched numpy: the reference the kernel is held to."""
    heading_from = _oldest(history, last_centres, HISTORY)
    way = last_centres - heading_from
    heading = _unit(way)
    has_heading = np.isfinite(history[:, :2]).all(axis=1).astype(float)
    if sure_motion is not None:
        has_heading = has_heading * np.clip(np.linalg.norm(way, axis=1) / sure_motion, 0.0, 1.0)
    towards = _unit(det_centres[None, :, :] - _oldest(history, last_centres, HISTORY - 1)[:, None, :])
    cos = np.clip((heading[:, None, :] * towards).sum(axis=2), -1.0, 1.0)
    agreement = (np.pi / 2.0 - np.arccos(cos)) / np.pi
    return has_heading[:, None] * agreement


def _compile():
    """The kernel: per track its two origins and heading, then per detection the agreement, as the reference."""
    @jit()
    def kernel(history, last, dets, sure, with_sure, out):  # pragma: no cover  (compiled; the reference is what coverage reads)
        n, m = out.shape
        for i in range(n):
            fu, fv = last[i, 0], last[i, 1]  # the observation HISTORY back (or the oldest known) ...
            tu, tv = last[i, 0], last[i, 1]  # ... and HISTORY - 1 back, where a detection's direction starts
            for k in range(HISTORY):
                u, v = history[i, 2 * k], history[i, 2 * k + 1]
                if np.isfinite(u) and np.isfinite(v):
                    fu, fv = u, v
                    if k < HISTORY - 1:
                        tu, tv = u, v
            wu, wv = last[i, 0] - fu, last[i, 1] - fv
            norm = np.sqrt(wu * wu + wv * wv)
            hu, hv = wu / (norm + 1e-6), wv / (norm + 1e-6)
            weight = 1.0 if np.isfinite(history[i, 0]) and np.isfinite(history[i, 1]) else 0.0
            if with_sure:
                weight = weight * min(max(norm / sure[i], 0.0), 1.0)
            for j in range(m):
                du, dv = dets[j, 0] - tu, dets[j, 1] - tv
                d = np.sqrt(du * du + dv * dv) + 1e-6
                cos = min(max(hu * (du / d) + hv * (dv / d), -1.0), 1.0)
                out[i, j] = weight * ((np.pi / 2.0 - np.arccos(cos)) / np.pi)

    return {"consistency": kernel}


_kernels = LazyKernels(_compile)
