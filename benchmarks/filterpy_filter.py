"""The tracker's filter done the way the original SORT does it: one filterpy ``KalmanFilter`` per track.

Plugged into any tracker (``make_tracker(name, kalman_filter=PerTrackFilterpy())``), it runs the
same association and lifecycle, so timing it against the batched filter isolates what batching
buys, for every tracker. It is also an independent check of the batched arithmetic.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter


class PerTrackFilterpy:
    """Predicts and updates each track with its own filterpy filter, in a Python loop."""

    def __init__(self) -> None:
        self._filters: list[KalmanFilter] = []

    def _filter(self, i: int, dim_x: int, dim_z: int | None) -> KalmanFilter:
        # One filter object per track row, reused (as SORT keeps one per track); the state is
        # copied in and out because the tracker owns it as stacked arrays.
        while len(self._filters) <= i:
            self._filters.append(KalmanFilter(dim_x=dim_x, dim_z=dim_z or 1))
        kf = self._filters[i]
        if kf.dim_x != dim_x or (dim_z is not None and kf.dim_z != dim_z):
            kf = self._filters[i] = KalmanFilter(dim_x=dim_x, dim_z=dim_z or 1)
        return kf

    def predict(self, x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x_new, P_new = np.empty_like(x), np.empty_like(P)
        for i in range(len(x)):
            kf = self._filter(i, x.shape[1], None)
            kf.x, kf.P = x[i].reshape(-1, 1).copy(), P[i].copy()
            kf.predict(F=F, Q=Q if Q.ndim == 2 else Q[i])
            x_new[i], P_new[i] = kf.x[:, 0], kf.P
        return x_new, P_new

    def update(
        self, x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        x_new, P_new = np.empty_like(x), np.empty_like(P)
        for i in range(len(x)):
            kf = self._filter(i, x.shape[1], H.shape[0])
            kf.x, kf.P = x[i].reshape(-1, 1).copy(), P[i].copy()
            kf.update(z[i].reshape(-1, 1), R=R if R.ndim == 2 else R[i], H=H)
            x_new[i], P_new[i] = kf.x[:, 0], kf.P
        return x_new, P_new
