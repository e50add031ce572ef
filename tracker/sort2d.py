"""``sort2d``: the original SORT (Bewley et al., 2016), reproduced decision for decision.

State ``[u, v, s, r, du, dv, ds]`` (box centre, area, aspect ratio w/h), measurement
``[u, v, s, r]``, constant velocity with dt = 1, IoU association, SORT's noise and lifecycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .association import Association, Measurement, Predicted, iou_box_stage
from .boxes import IMAGE_BOX, area_aspect_to_box, box_to_area_aspect
from .fixed_noise import FixedNoiseModel
from .lifecycle import LifecycleConfig
from .motion import constant_velocity


@dataclass(frozen=True)
class Sort2DConfig:
    """Parameters of the original SORT; the defaults are the paper's and its code's."""

    iou_threshold: float = 0.3  #: matched pairs with IoU below this are rejected
    max_age: int = 1  #: frames a track may go unmatched before it is deleted
    min_hits: int = 3  #: consecutive matches before a track is reported


class Sort2DModel(FixedNoiseModel):
    """Track model of the original SORT."""

    uses_depth = False
    position_names = ("u", "v")

    def __init__(self, config: Sort2DConfig = Sort2DConfig()) -> None:
        self.config = config
        self.lifecycle = LifecycleConfig(max_age=config.max_age, min_hits=config.min_hits, report_rule="sort")
        self.motion = constant_velocity(
            ["u", "v", "s", "r"],
            ["u", "v", "s"],
            measurement_var={"u": 1.0, "v": 1.0, "s": 10.0, "r": 10.0},
            process_var={"u": 1.0, "v": 1.0, "s": 1.0, "r": 1.0, "vu": 0.01, "vv": 0.01, "vs": 1e-4},
            initial_var={"u": 10.0, "v": 10.0, "s": 10.0, "r": 10.0, "vu": 1e4, "vv": 1e4, "vs": 1e4},
        )

    def measure_z(self, dets: np.ndarray) -> np.ndarray:
        return box_to_area_aspect(dets[:, IMAGE_BOX])

    def before_predict(self, x: np.ndarray) -> np.ndarray:
        """SORT stops a shrinking box from reaching a negative area by zeroing its area velocity."""
        x = x.copy()
        x[x[:, 6] + x[:, 2] <= 0, 6] = 0.0
        return x

    def image_boxes(self, x: np.ndarray, last_dets: np.ndarray) -> np.ndarray:
        out = np.full((len(x), 6), np.nan)
        return area_aspect_to_box(x[:, 0], x[:, 1], x[:, 2], x[:, 3], out=out)

    def associate(self, pred: Predicted, dets: np.ndarray, meas: Measurement) -> Association:
        return iou_box_stage(pred, dets, self.config.iou_threshold, volume=False)
