"""Batched linear Kalman filter: every live track predicted and updated at once as stacked arrays.

Shapes: means ``x`` are ``(N, n)``, covariances ``P`` are ``(N, n, n)``; noise matrices may be
shared ``(d, d)`` or per track ``(N, d, d)``. The arithmetic follows filterpy's ``KalmanFilter``
step for step (Joseph-form covariance update) so a track gives the same numbers either way.
"""

from __future__ import annotations

import numpy as np


def predict(x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Prior of all tracks: ``x' = F x``, ``P' = F P F^T + Q``."""
    x_new = x @ F.T
    P_new = F @ P @ F.T + Q
    return x_new, P_new


def project(x: np.ndarray, P: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Measurement-space mean ``H x`` and innovation covariance ``S = H P H^T + R`` of all tracks."""
    return x @ H.T, H @ P @ H.T + R


def update(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior of tracks ``x, P`` given one measurement each, ``z`` of shape ``(N, m)``."""
    n = x.shape[-1]
    y = z - x @ H.T
    PHT = P @ H.T
    S = H @ PHT + R
    K = PHT @ np.linalg.inv(S)
    x_new = x + np.einsum("nij,nj->ni", K, y)
    I_KH = np.eye(n) - K @ H
    P_new = I_KH @ P @ np.swapaxes(I_KH, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
    return x_new, P_new


def mahalanobis_sq(z: np.ndarray, mean_z: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Squared Mahalanobis distance of every measurement ``z (M, m)`` to every track ``(N, m)``.

    Returns ``(N, M)``; used for chi-square gating.
    """
    if len(mean_z) == 0 or len(z) == 0:
        return np.zeros((len(mean_z), len(z)))
    L = np.linalg.cholesky(S)  # (N, m, m)
    diff = z[None, :, :] - mean_z[:, None, :]  # (N, M, m)
    sol = np.linalg.solve(L[:, None, :, :], diff[..., None])[..., 0]
    return np.sum(sol * sol, axis=-1)
