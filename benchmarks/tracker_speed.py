"""Tracker step time per frame at 10/50/200/1000 objects, batched versus per-track filterpy filters.

Each scene has N people walking straight with box noise and 5% missed detections; every tracker
sees the same detections. Each tracker is timed with its batched filter and with one filterpy
filter per track (same association and lifecycle: ``benchmarks.filterpy_filter``); ``sort2d`` is
also timed against the whole original SORT loop (``benchmarks.filterpy_sort``). The process is
pinned to one core with one BLAS thread. Prints the median over repeats of the mean time per frame.
Then, where ../shared holds them, the same on real detections against the real peers (the original
SORT with ``--original-sort DIR``, roboflow's SORT, ByteTrack and OC-SORT): ``benchmarks.real_speed``.
Run: python -m benchmarks.tracker_speed [--objects 10 50 200 1000] [--frames 200] [--repeats 5] [--original-sort DIR]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads: one core means one BLAS thread too

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.common import machine_line, pin_to_one_core  # noqa: E402
from benchmarks.filterpy_filter import PerTrackFilterpy  # noqa: E402
from benchmarks.filterpy_sort import FilterpySort  # noqa: E402
from tracker import TRACKERS, make_tracker  # noqa: E402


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


def time_per_frame(variants: dict[str, tuple[Callable[[], Any], Callable[[Any, np.ndarray], Any]]], frames: list[np.ndarray], repeats: int) -> dict[str, float]:
    """Median seconds per frame of each ``(make, step)`` variant over ``repeats`` runs.

    The variants take turns within every repeat, so a slow spell of the machine (this is a
    shared VM) falls on all of them alike instead of skewing one ratio.
    """
    runs: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(repeats):
        for name, (make, step) in variants.items():
            t = make()
            start = time.perf_counter()
            for d in frames:
                step(t, d)
            runs[name].append((time.perf_counter() - start) / len(frames))
    return {name: statistics.median(r) for name, r in runs.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", type=int, nargs="+", default=[10, 50, 200, 1000])
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--trackers", nargs="+", default=list(TRACKERS), choices=list(TRACKERS))
    p.add_argument("--original-sort", type=str, default=os.environ.get("SORT3D_ORIGINAL_SORT"),
                   help="a clone of abewley/sort: also time it on the real detections (benchmarks.real_speed)")
    p.add_argument("--no-real", action="store_true", help="skip the real-detection table (MOT15, MOT17, MOT20-07 from ../shared)")
    args = p.parse_args()
    print(machine_line())
    print(pin_to_one_core())
    print(f"median of {args.repeats} interleaved runs x {args.frames} frames (half the runs at 1000 objects); ms per frame")
    header = (
        f"{'objects':>7} | {'tracker':<9} | {'batched':>8} | {'frames/s':>8} | {'per-track filterpy':>18} | {'speed-up':>8}"
        f" | {'original SORT loop':>18} | {'speed-up':>8}"
    )
    print(header)
    print("-" * len(header))
    for n in args.objects:
        frames = scene(n, args.frames)
        reps = args.repeats if n <= 200 else max(1, args.repeats // 2)
        for name in args.trackers:
            step = lambda t, d: t.step(d)  # noqa: E731
            variants = {
                "ours": (lambda: make_tracker(name), step),
                "loop": (lambda: make_tracker(name, kalman_filter=PerTrackFilterpy()), step),
            }
            if name == "sort2d":
                variants["sort"] = (FilterpySort, lambda t, d: t.update(d[:, [0, 1, 3, 4, 6]]))
            med = time_per_frame(variants, frames, reps)
            ours, loop = med["ours"], med["loop"]
            line = f"{n:>7} | {name:<9} | {ours * 1e3:8.3f} | {1 / ours:8.0f} | {loop * 1e3:18.3f} | {loop / ours:7.1f}x"
            if "sort" in med:
                line += f" | {med['sort'] * 1e3:18.3f} | {med['sort'] / ours:7.1f}x"
            print(line, flush=True)
    if not args.no_real:
        from benchmarks import real_speed

        print()
        print("real detections, against the real peers (python -m benchmarks.real_speed):")
        real_speed.main(["--repeats", str(max(1, args.repeats // 2 + 1))] + (["--original-sort", args.original_sort] if args.original_sort else []),
                        header=False)


if __name__ == "__main__":
    main()
