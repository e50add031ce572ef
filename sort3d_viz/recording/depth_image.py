"""Depth maps as the recording stores them: 16-bit millimetres."""

from __future__ import annotations

import numpy as np


def depth_millimetres(depth: np.ndarray) -> np.ndarray:
    """Depth in metres -> 16-bit millimetres (unknown 0, beyond 65.535 m clipped), in float32 passes.

    A map whose columns are all one (the ground plane's, a broadcast view) is converted once per row."""
    if depth.ndim == 2 and depth.shape[1] > 1 and depth.strides[1] == 0:
        out = np.empty(depth.shape, np.uint16)
        out[:] = depth_millimetres(np.ascontiguousarray(depth[:, :1]))
        return out
    with np.errstate(over="ignore", invalid="ignore"):
        mm = np.multiply(depth, np.float32(1000.0), dtype=np.float32)
    np.nan_to_num(mm, copy=False, nan=0.0, posinf=65535.0, neginf=0.0)
    np.clip(mm, 0.0, 65535.0, out=mm)
    np.rint(mm, out=mm)
    return mm.astype(np.uint16)
