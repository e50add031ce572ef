"""``sort2d``: the original SORT (Bewley et al., 2016), reproduced decision for decision.

State ``[u, v, s, r, du, dv, ds]`` (box centre, area, aspect ratio w/h), measurement
``[u, v, s, r]``, constant velocity with dt = 1, IoU association, SORT's noise and lifecycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import costs
from .assignment import Assignment, sort_assignment, sparse_sort_assignment
from .boxes import area_aspect_to_box, box_to_area_aspect
from .fixed_noise import FixedNoiseModel
from .lifecycle import LifecycleConfig
from .motion import constant_velocity
from .record import stage_record
from .tracker import Association, Measurement, Predicted


@dataclass(frozen=True)
class Sort2DConfig:
    """Parameters of the original SORT; the defaults are the paper's and its code's."""

    iou_threshold: float = 0.3  #: matched pairs with IoU below this are rejected
    max_age: int = 1  #: frames a track may go unmatched before it is deleted
    min_hits: int = 3  #: consecutive matches before a track is reported


def iou_stage(
    pred: Predicted,
    dets: np.ndarray,
    iou: np.ndarray,
    threshold: float,
    label: str,
) -> Association:
    """SORT's one-stage IoU association wrapped as a record (cost = 1 - IoU)."""
    return _stage_record(pred, dets, sort_assignment(iou, threshold), 1.0 - iou, iou >= threshold, threshold, label)


def _stage_record(
    pred: Predicted, dets: np.ndarray, a: Assignment, cost: np.ndarray, allowed: np.ndarray, threshold: float, label: str
) -> Association:
    stage = stage_record("iou", f"1 - {label}", f"{label} >= {threshold:g}", pred.ids, np.arange(len(dets)), cost, allowed, a.track_rows, a.det_cols)
    return Association.single(stage, a)


def iou_box_stage(pred: Predicted, dets: np.ndarray, threshold: float, volume: bool) -> Association:
    """SORT's association on image IoU, or on the descriptor boxes' volume IoU with ``volume``.

    With many boxes, only pairs that overlap along image x are scored (every other IoU is exactly
    0) and the association works on those pairs; the recorded matrices are the same as dense ones.
    """
    label = "IoU3D" if volume else "IoU"
    tracks, boxes = pred.boxes[:, [0, 1, 3, 4]], dets[:, [0, 1, 3, 4]]
    shape = (len(tracks), len(boxes))
    if shape[0] * shape[1] <= costs.SPARSE_PAIRS or threshold <= 0:
        iou = costs.iou_3d(pred.boxes, dets[:, :6]) if volume else costs.iou_2d(tracks, boxes)
        return iou_stage(pred, dets, iou, threshold, label)
    rows, cols = costs.iou_2d_candidates(tracks, boxes)
    if volume:
        values = costs.iou_3d_pairs(pred.boxes[rows], dets[cols, :6])
    else:
        values = costs.iou_2d_pairs(tracks[rows], boxes[cols])
    a = sparse_sort_assignment(shape, rows, cols, values, threshold)
    if a is None:
        iou = np.zeros(shape)
        iou[rows, cols] = values
        return iou_stage(pred, dets, iou, threshold, label)
    cost = np.ones(shape)
    cost[rows, cols] = 1.0 - values
    allowed = np.zeros(shape, bool)
    allowed[rows, cols] = values >= threshold
    return _stage_record(pred, dets, a, cost, allowed, threshold, label)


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
        return box_to_area_aspect(dets[:, [0, 1, 3, 4]])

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
