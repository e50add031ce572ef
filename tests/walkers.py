"""Synthetic scenes of many people walking through each other, for tests at scale."""

import numpy as np


def crossing_boxes(n: int, frames: int, seed: int) -> list[np.ndarray]:
    """``n`` boxes walking through each other in a small area, with misses and false positives."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, [1200, 700], (n, 2))
    vel = rng.uniform(-4, 4, (n, 2))
    out = []
    for k in range(frames):
        p = pos + vel * k + rng.normal(0, 2.0, (n, 2))
        boxes = np.column_stack([p, p + [40.0, 100.0], np.full(n, 0.9)])[rng.random(n) > 0.05]
        fp = rng.uniform(0, [1200, 700], (n // 10, 2))
        out.append(np.vstack([boxes, np.column_stack([fp, fp + [40.0, 100.0], np.full(len(fp), 0.5)])]))
    return out


def walking_descriptors(n: int, frames: int, seed: int) -> list[np.ndarray]:
    """(M, 7) descriptors of ``n`` people crossing each other at different depths."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, [1200, 700], (n, 2))
    vel = rng.uniform(-4, 4, (n, 2))
    depth = rng.uniform(3, 20, n)
    out = []
    for k in range(frames):
        p = pos + vel * k + rng.normal(0, 2.0, (n, 2))
        z = depth + rng.normal(0, 0.2, n)
        d = np.column_stack([p, z - 0.2, p + [40.0, 100.0], z + 0.2, np.full(n, 0.9)])
        out.append(d[rng.random(n) > 0.05])
    return out
