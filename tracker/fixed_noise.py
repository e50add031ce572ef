"""Shared parts of the SORT-family models: constant noise matrices and a fixed initial covariance."""

from __future__ import annotations

import numpy as np

from .lifecycle import LifecycleConfig
from .motion import MotionModel


class FixedNoiseModel:
    """Q, R and P0 are the motion model's own, the same for every track (as in the original SORT)."""

    motion: MotionModel
    lifecycle: LifecycleConfig

    def initiate(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """New tracks start at their measurement with zero velocity."""
        x0 = np.zeros((len(z), self.motion.dim_x))
        x0[:, : z.shape[1]] = z
        return x0, np.repeat(self.motion.P0[None], len(z), axis=0)

    def process_noise(self, x: np.ndarray) -> np.ndarray:
        return self.motion.Q

    def measurement_noise(self, x: np.ndarray, dets: np.ndarray) -> np.ndarray:
        return self.motion.R

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        return x
