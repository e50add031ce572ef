"""Detections + depth map -> the seed's 3D descriptor ``[x_min, y_min, z_min, x_max, y_max, z_max, conf]``.

The seed took the raw min/max depth inside the box, which mostly measures the background seen
around a person. ``robust`` (the default) reads only the box's central torso region and takes
percentiles, so the depth range is the person's, not the wall's behind them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

DepthStatistic = Literal["robust", "minmax"]


@dataclass(frozen=True)
class DescriptorConfig:
    statistic: DepthStatistic = "robust"
    #: central region used by ``robust``, as fractions of box width and height
    region_x: tuple[float, float] = (0.3, 0.7)
    region_y: tuple[float, float] = (0.15, 0.6)
    percentiles: tuple[float, float] = (20.0, 80.0)


def depth_range(depth: np.ndarray, box: np.ndarray, config: DescriptorConfig) -> tuple[float, float]:
    """``(z_min, z_max)`` of one ``[x1, y1, x2, y2]`` box in a metric depth map; NaN if no valid pixel."""
    h, w = depth.shape
    x1, y1, x2, y2 = box
    if config.statistic == "robust":
        bw, bh = x2 - x1, y2 - y1
        x1, x2 = x1 + config.region_x[0] * bw, x1 + config.region_x[1] * bw
        y1, y2 = y1 + config.region_y[0] * bh, y1 + config.region_y[1] * bh
    c0, c1 = int(np.clip(np.floor(x1), 0, w - 1)), int(np.clip(np.ceil(x2), 1, w))
    r0, r1 = int(np.clip(np.floor(y1), 0, h - 1)), int(np.clip(np.ceil(y2), 1, h))
    patch = depth[r0:max(r1, r0 + 1), c0:max(c1, c0 + 1)]
    valid = patch[np.isfinite(patch) & (patch > 0)]
    if valid.size == 0:
        return float("nan"), float("nan")
    if config.statistic == "minmax":
        return float(valid.min()), float(valid.max())
    lo, hi = np.percentile(valid, config.percentiles)
    return float(lo), float(hi)


def build_descriptors(dets: np.ndarray, z_range: np.ndarray | None) -> np.ndarray:
    """``(M, 5)`` ``[x1, y1, x2, y2, score]`` + ``(M, 2)`` depth ranges -> ``(M, 7)`` descriptors (z NaN if None)."""
    dets = np.asarray(dets, float).reshape(-1, 5)
    out = np.full((len(dets), 7), np.nan)
    out[:, [0, 1, 3, 4, 6]] = dets
    if z_range is not None:
        out[:, [2, 5]] = np.asarray(z_range, float).reshape(-1, 2)
    return out
