"""Shared parts of the SORT-family models: constant noise matrices and a fixed initial covariance."""

from __future__ import annotations

import numpy as np

from .association import Measurement, Predicted

from .lifecycle import LifecycleConfig
from .motion import MotionModel
from .view import View


class FixedNoiseModel:
    """Q, R and P0 are the motion model's own, the same for every track (as in the original SORT).

    These models work in the image alone: a frame's ``View`` changes nothing for them.
    """

    motion: MotionModel
    lifecycle: LifecycleConfig
    memory_names: tuple[str, ...] = ()  #: nothing is kept of a track beyond its filter
    noise_modes = None  #: one motion mode
    reupdate_after_gap = False  #: no re-update through gaps (SORT's)
    track_motion = None  #: the image motion is never read off the tracks (the original SORT does not)
    high_score = 0.0

    def initial_memory(self, n: int) -> np.ndarray:
        return np.empty((n, 0))

    def measure_z(self, dets: np.ndarray) -> np.ndarray:
        """The measurement vector of each detection (each model defines it)."""
        raise NotImplementedError

    def measure(self, dets: np.ndarray, view: View) -> Measurement:
        return Measurement(self.measure_z(dets), self.motion.R)

    def initiate(self, meas: Measurement, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """New tracks start at their measurement with zero velocity."""
        z = meas.z[cols]
        x0 = np.zeros((len(z), self.motion.dim_x))
        x0[:, : z.shape[1]] = z
        return x0, np.repeat(self.motion.P0[None], len(z), axis=0)

    def process_noise(self, x: np.ndarray, memory: np.ndarray | None = None) -> np.ndarray:
        return self.motion.Q

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        return x

    def compensate(self, x: np.ndarray, P: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
        return x, P

    def compensate_observations(self, last_dets: np.ndarray, memory: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
        return last_dets, memory

    def boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray:
        return self.image_boxes(x, last_dets)

    def image_boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray:
        """Descriptor boxes ``(N, 6)`` of states (each model defines it)."""
        raise NotImplementedError

    def output_boxes(self, x: np.ndarray, last_dets: np.ndarray, view: View) -> np.ndarray:
        return self.image_boxes(x, last_dets)

    def camera_points(self, x: np.ndarray, P: np.ndarray, view: View) -> None:
        """These models keep no position in metres (the seed variants mix pixels and depth)."""
        return None

    def detection_points(self, meas: Measurement, view: View) -> None:
        """... nor place detections in metres."""
        return None

    def gate_regions(self, pred: Predicted, view: View) -> None:
        """... and gate in pixels or IoU only."""
        return None

    def occluded(self, x: np.ndarray, last_dets: np.ndarray, matched: np.ndarray, missed: np.ndarray, view: View) -> np.ndarray:
        """No missed track counts as hidden: SORT's lifecycle has no occlusion allowance."""
        return np.zeros(len(missed), bool)
