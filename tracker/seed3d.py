"""The student report's two depth variants of SORT, kept as baselines.

``iou3d``: state ``[x, y, z, s, r, d, vx, vy, vz, vs, vd]`` (box centre in pixels, depth centre,
area, aspect, depth range), cost ``1 - IoU3D`` of the descriptor box with its depth slab.
``euclid3d``: state ``[x, y, z, vx, vy, vz]``, cost the Euclidean distance of centroids.
Both mix pixels with depth units exactly as the seed did; SORT's noise recipe and lifecycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import costs
from .assignment import gated_assignment
from .fixed_noise import FixedNoiseModel
from .lifecycle import LifecycleConfig
from .motion import constant_velocity
from .record import StageRecord
from .sort2d import area_aspect_to_box, iou_stage, with_depth
from .tracker import Association, Predicted


@dataclass(frozen=True)
class IoU3DConfig:
    """Seed variant 1: SORT on the 3D descriptor box."""

    iou_threshold: float = 0.1  #: 3D IoU below this rejects a match (3D IoU runs lower than 2D)
    max_age: int = 1  #: frames a track may go unmatched before it is deleted
    min_hits: int = 3  #: consecutive matches before a track is reported


@dataclass(frozen=True)
class Euclid3DConfig:
    """Seed variant 2: SORT on the descriptor's centroid ``(x px, y px, z depth)``."""

    max_distance: float = 40.0  #: centroid distance (pixels and depth units mixed) above which pairs never match
    max_age: int = 1  #: frames a track may go unmatched before it is deleted
    min_hits: int = 3  #: consecutive matches before a track is reported


def _centres(dets: np.ndarray) -> np.ndarray:
    return (dets[:, :3] + dets[:, 3:6]) / 2.0


class _SeedModel(FixedNoiseModel):
    """Shared parts: SORT-style constant noise, fixed initial covariance, SORT lifecycle."""

    uses_depth = True
    position_names = ("x", "y", "z")

    def __init__(self, max_age: int, min_hits: int) -> None:
        self.lifecycle = LifecycleConfig(max_age=max_age, min_hits=min_hits, report_rule="sort")


class IoU3DModel(_SeedModel):
    """Track model of the seed's 3D IoU variant."""

    def __init__(self, config: IoU3DConfig = IoU3DConfig()) -> None:
        super().__init__(config.max_age, config.min_hits)
        self.config = config
        meas = ["x", "y", "z", "s", "r", "d"]
        moving = ["x", "y", "z", "s", "d"]
        self.motion = constant_velocity(
            meas,
            moving,
            measurement_var={"x": 1.0, "y": 1.0, "z": 10.0, "s": 10.0, "r": 10.0, "d": 10.0},
            process_var={**{m: 1.0 for m in meas}, "vx": 0.01, "vy": 0.01, "vz": 0.01, "vs": 0.01, "vd": 1e-4},
            initial_var={**{m: 10.0 for m in meas}, **{"v" + m: 1e4 for m in moving}},
        )

    def measure(self, dets: np.ndarray) -> np.ndarray:
        c = _centres(dets)
        w = dets[:, 3] - dets[:, 0]
        h = dets[:, 4] - dets[:, 1]
        return np.stack([c[:, 0], c[:, 1], c[:, 2], w * h, w / h, dets[:, 5] - dets[:, 2]], axis=1)

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        """Keep area and depth range from being driven negative by their velocities (as SORT does for area)."""
        x = x.copy()
        x[x[:, 9] + x[:, 3] <= 0, 9] = 0.0
        x[x[:, 10] + x[:, 5] <= 0, 10] = 0.0
        return x

    def boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray:
        b = area_aspect_to_box(x[:, 0], x[:, 1], x[:, 3], x[:, 4])
        half = np.abs(x[:, 5]) / 2.0
        return with_depth(b, x[:, 2] - half, x[:, 2] + half)

    def associate(self, pred: Predicted, dets: np.ndarray, z: np.ndarray) -> Association:
        iou = costs.iou_3d(pred.boxes, dets[:, :6])
        return iou_stage(pred, dets, iou, self.config.iou_threshold, "IoU3D")


class Euclid3DModel(_SeedModel):
    """Track model of the seed's centroid variant; box size is the last matched detection's."""

    def __init__(self, config: Euclid3DConfig = Euclid3DConfig()) -> None:
        super().__init__(config.max_age, config.min_hits)
        self.config = config
        self.motion = constant_velocity(
            ["x", "y", "z"],
            ["x", "y", "z"],
            measurement_var={"x": 1.0, "y": 1.0, "z": 10.0},
            process_var={"x": 1.0, "y": 1.0, "z": 1.0, "vx": 0.01, "vy": 0.01, "vz": 0.01},
            initial_var={"x": 10.0, "y": 10.0, "z": 10.0, "vx": 1e4, "vy": 1e4, "vz": 1e4},
        )

    def measure(self, dets: np.ndarray) -> np.ndarray:
        return _centres(dets)

    def boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray:
        half = (last_dets[:, 3:6] - last_dets[:, 0:3]) / 2.0
        return np.concatenate([x[:, :3] - half, x[:, :3] + half], axis=1)

    def associate(self, pred: Predicted, dets: np.ndarray, z: np.ndarray) -> Association:
        centres = (pred.boxes[:, :3] + pred.boxes[:, 3:6]) / 2.0
        dist = costs.euclidean(centres, z)
        allowed = dist <= self.config.max_distance
        a = gated_assignment(dist, allowed)
        matched = dist[a.track_rows, a.det_cols]
        stage = StageRecord(
            name="euclidean",
            cost_label="centroid distance",
            track_ids=pred.ids,
            det_indices=np.arange(len(dets)),
            cost=dist,
            allowed=allowed,
            gate=f"distance <= {self.config.max_distance:g}",
            matched_track_ids=pred.ids[a.track_rows],
            matched_det_indices=a.det_cols,
            matched_costs=matched,
        )
        return Association((stage,), a.track_rows, a.det_cols, matched, np.zeros(len(a.track_rows), dtype=np.int64), a.unmatched_dets)
