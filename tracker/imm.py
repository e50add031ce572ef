"""Interacting multiple models (IMM) over stacked tracks: each track runs one filter per motion mode.

The modes share the state layout and differ in their process noise (a steady walker and a manoeuvring
dancer, say). Every frame the modes' estimates are mixed by how likely each is to have turned into the
other, each mode is predicted with its own noise, and a match weighs the modes by how well each
predicted the detection (Blom and Bar-Shalom's IMM). Association sees each track's most likely mode's
prediction; after a match the track's estimate is the modes' moment-matched combination. Shapes: ``x (N, r, n)``, ``P (N, r, n, n)``,
mode probabilities ``mu (N, r)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import LazyKernels, jit, use_reference


@dataclass(frozen=True)
class NoiseModes:
    """The motion modes of a model: the factor on its modal process noise in each, and how they interchange."""

    names: tuple[str, ...]
    scales: np.ndarray  #: (r,) multiplier of the model's modal noise (``TrackModel.modal_noise``) in each mode
    transition: np.ndarray  #: (r, r) probability per frame of going from mode i (row) to mode j (column)
    initial: np.ndarray  #: (r,) a new track's mode probabilities

    @classmethod
    def two(cls, names: tuple[str, str], scale: float, onset: float, end: float, initial: float) -> NoiseModes:
        """Two modes, the second's modal noise ``scale`` times the first's: per frame, the first turns into the
        second with probability ``onset`` and back with ``end``; a new track is in the second with ``initial``."""
        return cls(names, np.array([1.0, scale]), np.array([[1.0 - onset, onset], [end, 1.0 - end]]),
                   np.array([1.0 - initial, initial]))


def mix(x: np.ndarray, P: np.ndarray, mu: np.ndarray, transition: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The IMM interaction: each mode's starting estimate mixed from all modes' last posteriors.

    Returns the mixed ``x0 (N, r, n)``, ``P0 (N, r, n, n)`` and the predicted mode probabilities ``c (N, r)``.
    A numba kernel doing :func:`mix_reference`'s sums track by track (numpy's einsums over a few dozen
    tracks were the cost).
    """
    if use_reference() or len(x) == 0:
        return mix_reference(x, P, mu, transition)
    w, c = _mixing_weights(mu, transition)
    x0, P0 = np.empty(x.shape), np.empty(P.shape)
    _kernels["mix"](np.ascontiguousarray(w), np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(P, dtype=float), x0, P0)
    return x0, P0, c


def mix_reference(x: np.ndarray, P: np.ndarray, mu: np.ndarray, transition: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`mix` in numpy einsums: the reference the kernel is held to."""
    w, c = _mixing_weights(mu, transition)
    x0 = np.einsum("nij,nik->njk", w, x)
    d = x[:, None, :, :] - x0[:, :, None, :]  # (N, to j, from i, n)
    spread = np.einsum("nji,njia,njib->njab", np.swapaxes(w, 1, 2), d, d)
    P0 = np.einsum("nij,nikl->njkl", w, P) + spread
    return x0, P0, c


def _mixing_weights(mu: np.ndarray, transition: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The IMM's mixing weights ``w (N, from i, to j)`` and the predicted mode probabilities ``c (N, r)`` (the
    probability of being in mode j after the transition), which ``mix`` and its reference share."""
    c = mu @ transition
    return mu[:, :, None] * transition[None] / np.maximum(c[:, None, :], 1e-300), c


def combine(x: np.ndarray, P: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The moment-matched Gaussian of the modes: mean ``(N, n)`` and covariance ``(N, n, n)`` (a numba kernel
    doing :func:`combine_reference`'s sums)."""
    if use_reference() or len(x) == 0:
        return combine_reference(x, P, mu)
    N, _, n = x.shape
    xc, Pc = np.empty((N, n)), np.empty((N, n, n))
    _kernels["combine"](np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(P, dtype=float),
                        np.ascontiguousarray(mu, dtype=float), xc, Pc)
    return xc, Pc


def combine_reference(x: np.ndarray, P: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`combine` in numpy einsums: the reference the kernel is held to."""
    xc = np.einsum("nj,njk->nk", mu, x)
    d = x - xc[:, None, :]
    Pc = np.einsum("nj,njkl->nkl", mu, P) + np.einsum("nj,njk,njl->nkl", mu, d, d)
    return xc, Pc


def mode_probabilities(prior: np.ndarray, y: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Posterior mode probabilities ``(N, r)`` from the prior ``c`` and each mode's innovation ``y (N, r, m)``
    under its covariance ``S (N, r, m, m)`` (Gaussian likelihoods, normalised in log space)."""
    _, logdet = np.linalg.slogdet(S)
    sol = np.linalg.solve(S, y[..., None])[..., 0]
    loglik = -0.5 * (np.sum(y * sol, axis=-1) + logdet)
    loglik -= loglik.max(axis=1, keepdims=True)
    post = prior * np.exp(loglik)
    return post / post.sum(axis=1, keepdims=True)


class ModeStates:
    """Every track's estimate in each mode and its mode probabilities: what the IMM carries between frames.

    Association sees, for each track, the prediction of the mode it is most likely in (a walker's steady
    prediction is not widened by a manoeuvre it is not making); a match updates every mode, and the
    track's estimate is then the modes' combination.
    """

    def __init__(self, modes: NoiseModes, n: int) -> None:
        self.modes = modes
        r = len(modes.scales)
        self.x, self.P = np.empty((0, r, n)), np.empty((0, r, n, n))
        self.prob = self.prior = np.empty((0, r))  #: posterior after the last frame; predicted for this one

    def predict(self, model, kalman_filter, memory: np.ndarray) -> None:
        """Mix, then predict each mode with its own process noise (``model.modal_noise`` scaled)."""
        x0, P0, self.prior = mix(self.x, self.P, self.prob, self.modes.transition)
        N, r, n = x0.shape
        flat = model.before_predict(x0.reshape(N * r, n))
        memory = np.repeat(memory, r, axis=0)
        scale = np.tile(self.modes.scales, N) - 1.0
        Q = model.process_noise(flat, memory) + scale[:, None, None] * model.modal_noise(flat, memory)
        x, P = kalman_filter.predict(flat, P0.reshape(N * r, n, n), model.motion.F, Q)
        self.x, self.P = x.reshape(N, r, n), P.reshape(N, r, n, n)
        self.prob = self.prior  # unmatched tracks keep their predicted mode probabilities

    def compensate(self, model, view) -> None:
        """The modes' estimates move with the camera, as a single estimate would."""
        N, r, n = self.x.shape
        x, P = model.compensate(self.x.reshape(N * r, n), self.P.reshape(N * r, n, n), view)
        self.x, self.P = x.reshape(N, r, n), P.reshape(N, r, n, n)

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """Each track's prediction in its most likely mode: ``(N, n)``, ``(N, n, n)``."""
        rows = np.arange(len(self.prior))
        j = np.argmax(self.prior, axis=1)
        return self.x[rows, j].copy(), self.P[rows, j].copy()

    def update(self, rows: np.ndarray, z: np.ndarray, R: np.ndarray, H: np.ndarray, kalman_filter,
               unobserved_as_prior) -> tuple[np.ndarray, np.ndarray]:
        """Every mode of tracks ``rows`` takes its detection; returns their combined posteriors."""
        k, r, n = len(rows), self.x.shape[1], self.x.shape[2]
        xm, Pm = self.x[rows].reshape(k * r, n), self.P[rows].reshape(k * r, n, n)
        Rr = np.repeat(np.broadcast_to(R, (k,) + R.shape[-2:]), r, axis=0)
        zz, RR = unobserved_as_prior(np.repeat(z, r, axis=0), Rr, xm @ H.T)
        m = H.shape[0]
        y = (zz - xm @ H.T).reshape(k, r, m)
        S = (H @ Pm @ H.T + RR).reshape(k, r, m, m)
        self.prob = self.prob.copy()
        self.prob[rows] = mode_probabilities(self.prior[rows], y, S)
        xu, Pu = kalman_filter.update(xm, Pm, zz, H, RR)
        self.x[rows], self.P[rows] = xu.reshape(k, r, n), Pu.reshape(k, r, n, n)
        return combine(self.x[rows], self.P[rows], self.prob[rows])

    def restart(self, rows: np.ndarray, x: np.ndarray, P: np.ndarray) -> None:
        """Every mode of tracks ``rows`` starts again from one estimate (a track re-filtered through its gap)."""
        self.x[rows], self.P[rows] = x[:, None], P[:, None]

    def add(self, x0: np.ndarray, P0: np.ndarray) -> None:
        """New tracks: every mode at the birth estimate, mode probabilities as the modes say."""
        r = len(self.modes.scales)
        self.x = np.concatenate([self.x, np.repeat(x0[:, None], r, axis=1)])
        self.P = np.concatenate([self.P, np.repeat(P0[:, None], r, axis=1)])
        self.prob = np.concatenate([self.prob, np.repeat(self.modes.initial[None], len(x0), axis=0)])

    def keep(self, mask: np.ndarray) -> None:
        self.x, self.P, self.prob = self.x[mask], self.P[mask], self.prob[mask]
        if len(self.prior) == len(mask):
            self.prior = self.prior[mask]


def _compile() -> dict:
    """The kernels: the mixing and the combination of the modes, one track at a time."""
    compiled = jit()

    @compiled
    def mix_k(w, x, P, x0, P0):  # pragma: no cover  (compiled; the reference is what coverage reads)
        N, r, n = x.shape
        d = np.empty(n)
        for t in range(N):
            for j in range(r):  # x0_j = sum_i w_ij x_i;  P0_j = sum_i w_ij (P_i + (x_i - x0_j)(x_i - x0_j)^T)
                for a in range(n):
                    v = 0.0
                    for i in range(r):
                        v += w[t, i, j] * x[t, i, a]
                    x0[t, j, a] = v
                for a in range(n):
                    for b in range(n):
                        P0[t, j, a, b] = 0.0
                for i in range(r):
                    wij = w[t, i, j]
                    for a in range(n):
                        d[a] = x[t, i, a] - x0[t, j, a]
                    for a in range(n):
                        wd = wij * d[a]
                        for b in range(n):
                            P0[t, j, a, b] += wij * P[t, i, a, b] + wd * d[b]

    @compiled
    def combine_k(x, P, mu, xc, Pc):  # pragma: no cover
        N, r, n = x.shape
        d = np.empty(n)
        for t in range(N):
            for a in range(n):
                v = 0.0
                for j in range(r):
                    v += mu[t, j] * x[t, j, a]
                xc[t, a] = v
            for a in range(n):
                for b in range(n):
                    Pc[t, a, b] = 0.0
            for j in range(r):
                m = mu[t, j]
                for a in range(n):
                    d[a] = x[t, j, a] - xc[t, a]
                for a in range(n):
                    md = m * d[a]
                    for b in range(n):
                        Pc[t, a, b] += m * P[t, j, a, b] + md * d[b]

    return {"mix": mix_k, "combine": combine_k}


_kernels = LazyKernels(_compile)
