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
from .record import stage_record
from .boxes import area_aspect_to_box, with_depth
from .association import Association, Measurement, Predicted, iou_box_stage


@dataclass(frozen=True)
class IoU3DConfig:
    """Seed variant 1: SORT on the 3D descriptor box."""

    iou_threshold: float = 0.1  #: 3D IoU below this rejects a match (3D IoU runs lower than 2D)
    max_age: int = 1  #: frames a track may go unmatched before it is deleted
    min_hits: int = 3  #: consecutive matches before a track is reported
    use_depth: bool = True  #: False gives the 2D twin: state [x, y, s, r], 2D IoU, same threshold


@dataclass(frozen=True)
class Euclid3DConfig:
    """Seed variant 2: SORT on the descriptor's centroid ``(x px, y px, z depth)``."""

    max_distance: float = 40.0  #: centroid distance (pixels and depth units mixed) above which pairs never match
    max_age: int = 1  #: frames a track may go unmatched before it is deleted
    min_hits: int = 3  #: consecutive matches before a track is reported
    use_depth: bool = True  #: False gives the 2D twin: state [x, y], image distance


def _centres(dets: np.ndarray) -> np.ndarray:
    return (dets[:, :3] + dets[:, 3:6]) / 2.0


class _SeedModel(FixedNoiseModel):
    """Shared parts: SORT-style constant noise, fixed initial covariance, SORT lifecycle."""

    def __init__(self, max_age: int, min_hits: int, use_depth: bool) -> None:
        self.lifecycle = LifecycleConfig(max_age=max_age, min_hits=min_hits, report_rule="sort")
        self.uses_depth = use_depth
        self.position_names = ("x", "y", "z") if use_depth else ("x", "y")

    def _build(self, measured: list[str], moving: list[str], measurement_var: dict[str, float], slow: str | None) -> None:
        """SORT's recipe: unit process noise, velocities 0.01 (``slow``'s 1e-4), initial velocities 1e4."""
        process = {m: 1.0 for m in measured} | {"v" + m: 0.01 for m in moving}
        if slow is not None:
            process["v" + slow] = 1e-4
        self.motion = constant_velocity(
            measured, moving, measurement_var={m: measurement_var[m] for m in measured}, process_var=process,
            initial_var={m: 10.0 for m in measured} | {"v" + m: 1e4 for m in moving},
        )


class IoU3DModel(_SeedModel):
    """Track model of the seed's 3D IoU variant (or its 2D twin)."""

    def __init__(self, config: IoU3DConfig = IoU3DConfig()) -> None:
        super().__init__(config.max_age, config.min_hits, config.use_depth)
        self.config = config
        if config.use_depth:
            measured, moving, slow = ["x", "y", "z", "s", "r", "d"], ["x", "y", "z", "s", "d"], "d"
        else:
            measured, moving, slow = ["x", "y", "s", "r"], ["x", "y", "s"], "s"
        self._build(measured, moving, {"x": 1.0, "y": 1.0, "z": 10.0, "s": 10.0, "r": 10.0, "d": 10.0}, slow)
        self._i = {name: self.motion.index(name) for name in self.motion.state_names}

    def measure_z(self, dets: np.ndarray) -> np.ndarray:
        c = _centres(dets)
        w = dets[:, 3] - dets[:, 0]
        h = dets[:, 4] - dets[:, 1]
        if not self.config.use_depth:
            return np.stack([c[:, 0], c[:, 1], w * h, w / h], axis=1)
        return np.stack([c[:, 0], c[:, 1], c[:, 2], w * h, w / h, dets[:, 5] - dets[:, 2]], axis=1)

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        """Keep area and depth range from being driven negative by their velocities (as SORT does for area)."""
        x = x.copy()
        for q in ("s", "d") if self.config.use_depth else ("s",):
            i, v = self._i[q], self._i["v" + q]
            x[x[:, v] + x[:, i] <= 0, v] = 0.0
        return x

    def image_boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray:
        i = self._i
        b = area_aspect_to_box(x[:, i["x"]], x[:, i["y"]], x[:, i["s"]], x[:, i["r"]])
        if not self.config.use_depth:
            nan = np.full(len(x), np.nan)
            return with_depth(b, nan, nan)
        half = np.abs(x[:, i["d"]]) / 2.0
        return with_depth(b, x[:, i["z"]] - half, x[:, i["z"]] + half)

    def associate(self, pred: Predicted, dets: np.ndarray, meas: Measurement) -> Association:
        return iou_box_stage(pred, dets, self.config.iou_threshold, volume=self.config.use_depth)


class Euclid3DModel(_SeedModel):
    """Track model of the seed's centroid variant (or its 2D twin); box size is the last matched detection's."""

    def __init__(self, config: Euclid3DConfig = Euclid3DConfig()) -> None:
        super().__init__(config.max_age, config.min_hits, config.use_depth)
        self.config = config
        axes = ["x", "y", "z"] if config.use_depth else ["x", "y"]
        self._k = len(axes)
        self._build(axes, axes, {"x": 1.0, "y": 1.0, "z": 10.0}, None)

    def measure_z(self, dets: np.ndarray) -> np.ndarray:
        return _centres(dets)[:, : self._k]

    def image_boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray:
        half = (last_dets[:, 3:6] - last_dets[:, 0:3]) / 2.0
        centre = _centres(last_dets)
        centre[:, : self._k] = x[:, : self._k]
        if not self.config.use_depth:
            centre[:, 2] = np.nan
        return np.concatenate([centre - half, centre + half], axis=1)

    def associate(self, pred: Predicted, dets: np.ndarray, meas: Measurement) -> Association:
        centres = _centres(pred.boxes)[:, : self._k]
        dist = costs.euclidean(centres, meas.z)
        allowed = dist <= self.config.max_distance
        a = gated_assignment(dist, allowed)
        stage = stage_record("euclidean", "centroid distance", f"distance <= {self.config.max_distance:g}", pred.ids, np.arange(len(dets)), dist, allowed, a.track_rows, a.det_cols)
        return Association.single(stage, a)
