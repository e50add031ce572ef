"""Batched linear Kalman filter: every live track predicted and updated at once as stacked arrays.

Shapes: means ``x`` are ``(N, n)``, covariances ``P`` are ``(N, n, n)``; noise matrices may be
shared ``(d, d)`` or per track ``(N, d, d)``. The arithmetic follows filterpy's ``KalmanFilter``
step for step (Joseph-form covariance update) so a track gives the same numbers either way.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .kernels import LazyKernels, jit, use_reference


def predict(x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Prior of all tracks: ``x' = F x``, ``P' = F P F^T + Q``."""
    x_new = x @ F.T
    P_new = F @ P @ F.T + Q
    return x_new, P_new


def project(x: np.ndarray, P: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Measurement-space mean ``H x`` and innovation covariance ``S = H P H^T + R`` of all tracks."""
    return x @ H.T, H @ P @ H.T + R


#: answers about model matrices, by array; only read-only arrays (the models') are remembered
_STRUCTURE_CACHE: dict[tuple[str, int], tuple[np.ndarray, bool]] = {}


def _remembered(question: str, array: np.ndarray, answer: Callable[[np.ndarray], bool]) -> bool:
    """``answer(array)``, looked up instead of recomputed when ``array`` is a read-only model matrix."""
    hit = _STRUCTURE_CACHE.get((question, id(array)))
    if hit is not None and hit[0] is array:
        return hit[1]
    result = answer(array)
    if not array.flags.writeable:
        _STRUCTURE_CACHE[(question, id(array))] = (array, result)
    return result


def _selection(H: np.ndarray) -> bool:
    """True when H just picks the first ``m`` state components (then products with H are slices)."""
    return _remembered("selection", H, lambda a: a.shape[0] <= a.shape[1] and np.array_equal(a, np.eye(*a.shape)))


def update(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior of tracks ``x, P`` given one measurement each, ``z`` of shape ``(N, m)``.

    When ``H`` selects the leading state components (every model here) this is a numba kernel doing
    :func:`update_reference`'s algebra track by track (at a frame's few dozen tracks numpy's batched
    small products were the cost); otherwise the reference itself. The kernel solves with ``S``'s Cholesky
    factor in its loop (numba's LAPACK binding for ``inv`` doubled its first compile, 2.0 -> 1.0 s); an ``S``
    that is not positive definite there leaves non-finite values, and those frames take the reference.
    """
    if use_reference() or not _selection(H) or x.shape[0] == 0:
        return update_reference(x, P, z, H, R)
    N, m = z.shape
    c = np.ascontiguousarray
    R = c(np.broadcast_to(R, (N, m, m)), dtype=float)
    x_new, P_new = np.empty(x.shape), np.empty(P.shape)
    _kernels["update"](c(x, dtype=float), c(P, dtype=float), c(z, dtype=float), R, x_new, P_new)
    if not (np.isfinite(x_new).all() and np.isfinite(P_new).all()):
        return update_reference(x, P, z, H, R)
    return x_new, P_new


def update_reference(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`update` in batched numpy, filterpy's step with Joseph's covariance form.

    When ``H`` selects the leading state components, its products are taken as slices and the Joseph
    form is expanded accordingly: the same result as filterpy's matrix products up to rounding (tested
    to 1e-9), for a fraction of the work.
    """
    n = x.shape[-1]
    m = H.shape[0]
    if _selection(H):
        y = z - x[:, :m]
        S = P[:, :m, :m] + R
        K = P[:, :, :m] @ np.linalg.inv(S)
        x_new = x + np.einsum("nij,nj->ni", K, y)
        # Joseph form with H selecting components: (I - KH) P (I - KH)^T + K R K^T, using
        # (I - KH) P = P - K P[:m, :] and A (I - KH)^T = A - A[:, :m] K^T.
        # A (I - KH)^T + K R K^T = A - (A[:, :m] - K R) K^T: one batched product fewer.
        A = P - K @ P[:, :m, :]
        KR = K * np.diagonal(R, axis1=-2, axis2=-1)[..., None, :] if _diagonal(R) else K @ R
        P_new = A - (A[:, :, :m] - KR) @ np.swapaxes(K, -1, -2)
        return x_new, P_new
    y = z - x @ H.T
    PHT = P @ H.T
    S = H @ PHT + R
    K = PHT @ np.linalg.inv(S)
    I_KH = np.eye(n) - K @ H
    x_new = x + np.einsum("nij,nj->ni", K, y)
    P_new = I_KH @ P @ np.swapaxes(I_KH, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
    return x_new, P_new


#: variance given to a measurement component that was not observed (its prior mean stands in)
UNOBSERVED_VAR = 1e12


def unobserved_as_prior(z: np.ndarray, R: np.ndarray, prior_z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Measurements ``z (N, m)`` whose NaN components are replaced by the prior ``H x`` with no weight.

    A component that was not seen (a foot above the horizon, a pixel without depth) then leaves
    the state as it was, while the seen ones update it as usual. ``R`` comes back per row if needed.
    """
    missing = ~np.isfinite(z)
    if not missing.any():
        return z, R
    z = np.where(missing, prior_z, z)
    R = np.array(np.broadcast_to(R, (len(z),) + R.shape[-2:]))
    r, k = np.nonzero(missing)
    R[r, k, :] = 0.0
    R[r, :, k] = 0.0
    R[r, k, k] = UNOBSERVED_VAR
    return z, R


def _diagonal(R: np.ndarray) -> bool:
    """True when every noise matrix in ``R`` is diagonal."""
    d = R.shape[-1]
    return _remembered("diagonal", R, lambda a: not np.any(a.reshape(-1, d * d)[:, ~np.eye(d, dtype=bool).ravel()]))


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


def _compile() -> dict:
    """The update kernel: per track, :func:`update_reference`'s selection-H algebra with its products as loops."""
    compiled = jit()

    @compiled
    def update_k(x, P, z, R, x_new, P_new):  # pragma: no cover  (compiled; the reference is what coverage reads)
        N, n = x.shape
        m = z.shape[1]
        L, K = np.empty((m, m)), np.empty((n, m))
        A, D = np.empty((n, n)), np.empty((n, m))
        for t in range(N):
            for a in range(m):  # S = P[:m, :m] + R = L L^T (Cholesky; S is at most 6 x 6)
                for b in range(a + 1):
                    v = P[t, a, b] + R[t, a, b]
                    for c in range(b):
                        v -= L[a, c] * L[b, c]
                    L[a, b] = np.sqrt(v) if a == b else v / L[b, b]
            for a in range(n):  # row a of K = P[:, :m] S^-1 solves S k = P[:m, a]: L y = P[:m, a], then L^T k = y
                for b in range(m):
                    v = P[t, b, a]
                    for c in range(b):
                        v -= L[b, c] * K[a, c]
                    K[a, b] = v / L[b, b]
                for b in range(m - 1, -1, -1):
                    v = K[a, b]
                    for c in range(b + 1, m):
                        v -= L[c, b] * K[a, c]
                    K[a, b] = v / L[b, b]
            for a in range(n):  # x + K (z - x[:m])
                v = x[t, a]
                for b in range(m):
                    v += K[a, b] * (z[t, b] - x[t, b])
                x_new[t, a] = v
            for a in range(n):  # A = P - K P[:m, :]
                for b in range(n):
                    A[a, b] = P[t, a, b]
                for c in range(m):
                    k = K[a, c]
                    for b in range(n):
                        A[a, b] -= k * P[t, c, b]
            for a in range(n):  # D = A[:, :m] - K R
                for b in range(m):
                    D[a, b] = A[a, b]
                for c in range(m):
                    k = K[a, c]
                    for b in range(m):
                        D[a, b] -= k * R[t, c, b]
            for a in range(n):  # P' = A - D K^T
                for b in range(n):
                    v = A[a, b]
                    for c in range(m):
                        v -= D[a, c] * K[b, c]
                    P_new[t, a, b] = v

    return {"update": update_k}


_kernels = LazyKernels(_compile)
