"""Tracker step time per frame at 10/50/200/1000 objects, against SORT's per-track filterpy loop.

Each scene has N people walking straight with box noise and 5% missed detections; every tracker
sees the same detections. Prints the median over repeats of the mean time per frame.
Run: python -m benchmarks.tracker_speed [--objects 10 50 200 1000] [--frames 200] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from benchmarks.common import machine_line
from benchmarks.filterpy_sort import FilterpySort
from tracker import TRACKERS, make_tracker


def scene(n_objects: int, frames: int, seed: int = 0) -> list[np.ndarray]:
    """Descriptors ``(M, 7)`` per frame for ``n_objects`` walkers on a grid that never overlap."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n_objects)))
    gx, gy = np.meshgrid(np.arange(side), np.arange(side))
    start = np.stack([gx.ravel() * 120.0, gy.ravel() * 260.0], axis=1)[:n_objects]
    vel = rng.uniform(-1.5, 1.5, (n_objects, 2))
    depth = rng.uniform(3, 30, n_objects)
    out = []
    for k in range(frames):
        pos = start + vel * k
        noise = rng.normal(0, 1.5, (n_objects, 4))
        boxes = np.column_stack([pos, pos + [40.0, 100.0]]) + noise
        keep = rng.random(n_objects) > 0.05
        z = depth + 0.01 * k
        d = np.column_stack([boxes[:, 0], boxes[:, 1], z - 0.2, boxes[:, 2], boxes[:, 3], z + 0.2, np.full(n_objects, 0.9)])
        out.append(d[keep])
    return out


def time_per_frame(step, frames: list[np.ndarray], repeats: int, make) -> float:
    runs = []
    for _ in range(repeats):
        t = make()
        start = time.perf_counter()
        for d in frames:
            step(t, d)
        runs.append((time.perf_counter() - start) / len(frames))
    return statistics.median(runs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", type=int, nargs="+", default=[10, 50, 200, 1000])
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    print(machine_line())
    print(f"median of {args.repeats} runs x {args.frames} frames; times are ms per frame")
    header = f"{'objects':>7} | {'filterpy loop':>13} | " + " | ".join(f"{n:>9}" for n in TRACKERS) + " | sort2d speed-up"
    print(header)
    print("-" * len(header))
    for n in args.objects:
        frames = scene(n, args.frames)
        reps = args.repeats if n <= 200 else max(1, args.repeats // 2)
        ref = time_per_frame(lambda t, d: t.update(d[:, [0, 1, 3, 4, 6]]), frames, reps, FilterpySort)
        ours = {name: time_per_frame(lambda t, d: t.step(d), frames, reps, lambda name=name: make_tracker(name)) for name in TRACKERS}
        cells = " | ".join(f"{ours[name] * 1e3:9.3f}" for name in TRACKERS)
        print(f"{n:>7} | {ref * 1e3:13.3f} | {cells} | {ref / ours['sort2d']:.1f}x")


if __name__ == "__main__":
    main()
