"""Box conversions shared by the trackers: SORT's ``[u, v, s, r]`` and descriptor boxes with depth."""

from __future__ import annotations

import numpy as np

#: the image box ``[x1, y1, x2, y2]`` within a descriptor row ``[x1, y1, z1, x2, y2, z2, conf]`` or a 6-column box
IMAGE_BOX = np.array([0, 1, 3, 4])
IMAGE_BOX.flags.writeable = False


def image_centres(boxes: np.ndarray) -> np.ndarray:
    """The image centres ``(N, 2)`` of descriptor boxes ``[x1, y1, z1, x2, y2, z2, ...]``."""
    b = boxes[:, IMAGE_BOX]
    return (b[:, :2] + b[:, 2:]) / 2.0


def moved_points(points: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """Image points ``(..., 2)`` moved by an image motion ``(2, 3)`` (``[A | t]``: ``A p + t``; NaN stays NaN)."""
    return points @ motion[:, :2].T + motion[:, 2]


def moved_boxes(boxes: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """Descriptor boxes ``(N, >= 6)`` with their image corners moved by an image motion ``(2, 3)`` (depths stay)."""
    out = boxes.copy()
    for corner in ([0, 1], [3, 4]):
        out[:, corner] = moved_points(boxes[:, corner], motion)
    return out


def box_to_area_aspect(boxes: np.ndarray) -> np.ndarray:
    """``[x1, y1, x2, y2]`` -> ``[u, v, s, r]`` exactly as SORT's ``convert_bbox_to_z``."""
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    out = np.empty((len(boxes), 4))
    out[:, 0] = boxes[:, 0] + w / 2.0
    out[:, 1] = boxes[:, 1] + h / 2.0
    out[:, 2] = w * h
    out[:, 3] = w / h
    return out


def area_aspect_to_box(
    u: np.ndarray, v: np.ndarray, s: np.ndarray, r: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """``u, v, s, r`` -> ``[x1, y1, x2, y2]`` as SORT's ``convert_x_to_bbox`` (NaN when s*r < 0).

    With ``out`` (N, 6), writes the corners into its columns 0, 1, 3, 4 (a descriptor box) instead.
    """
    sr = s * r
    w = np.sqrt(sr, out=np.full_like(sr, np.nan), where=sr >= 0)
    h = s / w
    if out is None:
        out = np.empty((len(u), 4))
        cols = (0, 1, 2, 3)
    else:
        cols = (0, 1, 3, 4)
    out[:, cols[0]] = u - w / 2.0
    out[:, cols[1]] = v - h / 2.0
    out[:, cols[2]] = u + w / 2.0
    out[:, cols[3]] = v + h / 2.0
    return out


def with_depth(boxes2d: np.ndarray, z_lo: np.ndarray | float, z_hi: np.ndarray | float) -> np.ndarray:
    """Assemble ``[x1, y1, z1, x2, y2, z2]`` from a 2D box and a depth range."""
    out = np.empty((len(boxes2d), 6))
    out[:, 0:2] = boxes2d[:, 0:2]
    out[:, 3:5] = boxes2d[:, 2:4]
    out[:, 2] = z_lo
    out[:, 5] = z_hi
    return out
