"""Offline gap filling of finished tracks (``run --interpolate``): not part of online tracking.

Published "offline" numbers (ByteTrack's, UCMCTrack's, StrongSORT's) fill each track's short gaps after
the run: ``linear`` draws the box on the straight line between the frames either side of a gap (ByteTrack's
and UCMCTrack's interpolation); ``gaussian`` then regresses every track's box coordinates on time as
StrongSORT's GSI does (scikit-learn's Gaussian process, a fixed RBF kernel whose length scale shrinks as
the track grows).
Before that, each reported track gets back the frames the online run matched it without reporting it (while
it waited to be confirmed, or to be sure after a gap): its own detections, as UCMCTrack's and ByteTrack's
offline runs write them.
Rows are MOTChallenge's ``frame, id, x, y, w, h, score, ...``; filled rows are returned marked as such.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from tracker import StepRecord
from tracker.boxes import IMAGE_BOX

from .errors import UserError
from .id_lookup import among

Interpolation = Literal["linear", "gaussian"]
INTERPOLATIONS: tuple[str, ...] = ("linear", "gaussian")
#: gaps longer than this are left open (a person who was away that long may not have walked straight)
MAX_GAP_SECONDS = 1.0
#: StrongSORT's GSI ``tau``: the smoothing length scale is ``tau * log(tau^3 / n)`` frames, within [1/tau, tau^2]
GSI_TAU = 10.0
_NEEDS_SKLEARN = "--interpolate gaussian needs scikit-learn: pip install 'sort3d-viz[offline]'"


def max_gap_frames(fps: float, seconds: float = MAX_GAP_SECONDS) -> int:
    """The longest gap (in missing frames) that is filled at this frame rate: 20 frames at 20 fps, 30 at 30 fps."""
    return max(1, round(seconds * fps))


def unreported_matches(record: StepRecord, descriptors: np.ndarray) -> np.ndarray:
    """Rows ``[frame, id, x, y, w, h, score]`` of the detections tracks took (or were born from) this frame without
    being reported: a track waiting to be confirmed, or re-found and waiting to be sure. Offline, once a track is
    known to have been reported, these are its frames too (UCMCTrack's and ByteTrack's offline look-back)."""
    ids = np.concatenate([record.matched_track_ids, record.births]).astype(np.int64)
    dets = np.concatenate([record.matched_det_indices, record.birth_det_indices]).astype(np.int64)
    keep = ~among(ids, record.output_ids) & (dets >= 0)
    ids, dets = ids[keep], dets[keep]
    b = descriptors[dets][:, IMAGE_BOX]
    return np.column_stack([np.full(len(ids), record.frame, float), ids, b[:, :2], b[:, 2:] - b[:, :2], descriptors[dets, 6]])


def interpolate_rows(rows: np.ndarray, max_gap: int, kind: Interpolation = "linear",
                     held: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``rows`` (R, >= 6) with each track's gaps of at most ``max_gap`` frames filled, sorted by frame then id,
    and a boolean mask of the rows that were filled. A filled row copies the earlier row's other columns
    (score included): it is where the track would have been, not a detection. ``held`` rows (``unreported_matches``)
    of tracks that ``rows`` report come in first, filled too: detections the online run took but did not report."""
    if kind not in INTERPOLATIONS:
        raise InterpolationError(f"unknown interpolation {kind!r}; choose from {', '.join(INTERPOLATIONS)}")
    rows = np.asarray(rows, float)
    if rows.size == 0:
        return rows.reshape(0, max(rows.shape[-1] if rows.ndim == 2 else 10, 6)), np.zeros(0, bool)
    was_held = np.zeros(len(rows), bool)
    if held is not None and len(held):
        held = np.asarray(held, float)
        held = held[np.isin(held[:, 1], rows[:, 1])]
        extra = np.full((len(held), rows.shape[1]), -1.0)
        n = min(held.shape[1], rows.shape[1])
        extra[:, :n] = held[:, :n]
        rows, was_held = np.concatenate([rows, extra]), np.r_[was_held, np.ones(len(extra), bool)]
    out, filled = [], []
    for track in np.unique(rows[:, 1]):
        sel = rows[:, 1] == track
        order = np.argsort(rows[sel, 0], kind="stable")
        t, t_held = rows[sel][order], was_held[sel][order]
        frames = t[:, 0].astype(np.int64)
        gaps = np.diff(frames) - 1
        new = []
        for i in np.flatnonzero((gaps >= 1) & (gaps <= max_gap)):
            f0, f1 = frames[i], frames[i + 1]
            k = np.arange(f0 + 1, f1)
            w = ((k - f0) / (f1 - f0))[:, None]
            r = np.repeat(t[i][None], len(k), axis=0)
            r[:, 0] = k
            r[:, 2:6] = (1.0 - w) * t[i, 2:6] + w * t[i + 1, 2:6]
            new.append(r)
        both = np.concatenate([t] + new) if new else t
        mark = np.r_[t_held, np.ones(len(both) - len(t), bool)]
        order = np.argsort(both[:, 0], kind="stable")
        both, mark = both[order], mark[order]
        if kind == "gaussian":
            both = _smoothed(both)
        out.append(both)
        filled.append(mark)
    result, mask = np.concatenate(out), np.concatenate(filled)
    order = np.lexsort((result[:, 1], result[:, 0]))
    return result[order], mask[order]


class InterpolationError(UserError):
    """An interpolation that cannot run here (its library is not installed)."""


def check_available(kind: str) -> None:
    """Raise InterpolationError, before a run starts, when ``kind`` cannot run here."""
    if kind not in INTERPOLATIONS:
        raise InterpolationError(f"--interpolate {kind!r}: choose {' or '.join(INTERPOLATIONS)}")
    if kind == "gaussian":
        try:
            import sklearn  # noqa: F401
        except ImportError:
            raise InterpolationError(_NEEDS_SKLEARN) from None


def _smoothed(track: np.ndarray) -> np.ndarray:
    """One track's box coordinates regressed on time (StrongSORT's GSI: a GP with fixed RBF kernel per coordinate)."""
    try:
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise InterpolationError(_NEEDS_SKLEARN) from exc
    n = len(track)
    scale = float(np.clip(GSI_TAU * np.log(GSI_TAU**3 / n), 1.0 / GSI_TAU, GSI_TAU**2))
    out = track.copy()
    t = track[:, :1]
    for col in range(2, 6):
        gpr = GaussianProcessRegressor(RBF(scale, "fixed"))
        gpr.fit(t, track[:, col])
        out[:, col] = gpr.predict(t)
    return out
