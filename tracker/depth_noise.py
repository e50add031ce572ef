"""The depth tracker's noise: in the image proportional to box size, in metres a white-noise acceleration.

The acceleration is that of the motion mode (steady or manoeuvring, ``imm``) times a scale that adapts to
the sequence: when confident one-frame matches fit worse than the model says (a moving camera nobody
compensated, a rough self-calibration), it grows until they do not.
"""

from __future__ import annotations

import math

import numpy as np

from . import costs
from .depth_config import DepthConfig
from .imm import NoiseModes
from .motion import acceleration_block


def image_std(w: np.ndarray, h: np.ndarray, factor: float) -> list[np.ndarray]:
    """Standard deviations of ``[u, v, w, h]`` (or their velocities) proportional to box size (DeepSORT's)."""
    return [factor * w, factor * h, factor * w, factor * h]


def diagonal(stds: list[np.ndarray]) -> np.ndarray:
    """``(N, d, d)`` diagonal covariances from ``d`` arrays of standard deviations ``(N,)``."""
    s = np.stack(stds, axis=1) ** 2
    out = np.zeros(s.shape + (s.shape[1],))
    idx = np.arange(s.shape[1])
    out[:, idx, idx] = s
    return out


class MotionNoise:
    """Process noise of a state ``[u, v, w, h, metric..., velocities...]`` with ``k`` metric axes."""

    def __init__(self, config: DepthConfig, metric_dim: int, dim_z: int, dim_x: int) -> None:
        self.config, self.metric_dim, self.dim_z, self.dim_x = config, metric_dim, dim_z, dim_x
        dt = 1.0 / config.frame_rate
        # Per-frame units: velocities in metres per frame, so the acceleration variance is per frame^4.
        self.acc_var = (config.acceleration_std * dt * dt) ** 2
        self.scale = 1.0  #: current multiplier of the acceleration variance (adaptive)
        self.measurement_scale = 1.0  #: current multiplier of the image measurement variance (adaptive)
        self._median_image_nis = costs.chi2_quantile(0.5, 4)  #: a consistent image model's median NIS (u, v, w, h)
        self._median_nis = costs.chi2_quantile(0.5, max(metric_dim, 1))  #: what a consistent model's median NIS is
        self.modes = self._modes(config, dt) if metric_dim else None

    @staticmethod
    def _modes(c: DepthConfig, dt: float) -> NoiseModes | None:
        """Steady and manoeuvring modes (per-second rates turned into per-frame probabilities); None: one mode."""
        if c.manoeuvre_acceleration_std is None or c.manoeuvre_acceleration_std == c.acceleration_std:
            return None
        ratio = (c.manoeuvre_acceleration_std / c.acceleration_std) ** 2
        onset, end = -math.expm1(-c.manoeuvre_onset_rate * dt), -math.expm1(-c.manoeuvre_end_rate * dt)
        return NoiseModes.two(("steady", "manoeuvring"), ratio, onset, end, c.manoeuvre_initial)

    def _set_acceleration(self, Q: np.ndarray) -> None:
        """Write the metric white-noise acceleration blocks into ``Q`` (N, d, d)."""
        block = acceleration_block(self.acc_var * self.scale)
        for a in range(self.metric_dim):
            i, j = 4 + a, self.dim_z + 4 + a
            Q[:, i, i], Q[:, i, j], Q[:, j, i], Q[:, j, j] = block[0, 0], block[0, 1], block[1, 0], block[1, 1]

    def process(self, x: np.ndarray) -> np.ndarray:
        """``Q (N, d, d)`` of the steady mode: box-proportional in the image, acceleration in metres."""
        c, k = self.config, self.metric_dim
        Q = np.zeros((len(x), self.dim_x, self.dim_x))
        diag = np.einsum("nii->ni", Q)  # a writable view of every Q's diagonal: the image parts go straight in
        sizes = x[:, [2, 3, 2, 3]]
        np.square(c.std_position * sizes, out=diag[:, :4])
        np.square(c.std_velocity * sizes, out=diag[:, self.dim_z:self.dim_z + 4])
        if k:
            self._set_acceleration(Q)
        return Q

    def modal(self, x: np.ndarray) -> np.ndarray:
        """The part of ``process`` the motion modes scale: the metric acceleration alone."""
        Q = np.zeros((len(x), self.dim_x, self.dim_x))
        self._set_acceleration(Q)
        return Q

    def adapt(self, nis: np.ndarray) -> None:
        """Scale the acceleration noise so confident one-frame matches (their NIS) fit as well as the model says."""
        c = self.config
        expected, rate, top, scale = self._median_nis, c.noise_adaptation, c.max_noise_scale, self.scale
        for v in nis.tolist():  # multiplicative steps towards the expected value, one per match (plain floats: fast)
            scale = min(max(scale * (min(v, 50.0) / expected) ** rate, 1.0), top)
        self.scale = scale

    def adapts_measurement(self, matches: int) -> bool:
        """Whether a frame with this many confident matches moves the image measurement noise (enough of them
        for their median to say something, and the adaptation on)."""
        c = self.config
        return c.measurement_noise_adaptation > 0 and matches >= c.measurement_noise_min_matches

    def adapt_measurement(self, nis: np.ndarray) -> None:
        """Scale the image measurement noise by one step so that a frame's confident matches (their image NIS)
        fit as well as the model says; never below the configured noise."""
        c = self.config
        if not self.adapts_measurement(len(nis)):
            return
        step = (float(np.median(nis)) / self._median_image_nis) ** c.measurement_noise_adaptation
        self.measurement_scale = min(max(self.measurement_scale * step, 1.0), c.max_measurement_noise_scale)
