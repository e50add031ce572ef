"""Tracker speed on real detections, against the real peers: frames per second of the update call alone.

Every tracker gets the same detections of MOT15 train (every sequence in ../shared), MOT17 train
public FRCNN and MOT20-07, prepared before the clock starts (descriptors, the frame's view, the
peers' own input objects), one process pinned to one core with one BLAS thread, best of
``--repeats`` runs, the trackers taking turns. Columns:

- ``sort2d`` / ``depth``: ours, ``step()`` with its full ``StepRecord`` (what the debugger needs);
  ``depth`` with the geometry depth a default run uses. ``sort2d`` is the fused step
  (``tracker/sort_fused.py``); ``sort2d (loop)`` the shared loop on the same model, same records.
- ``original SORT``: ``abewley/sort`` itself, ``update()`` — give a clone with ``--original-sort DIR``
  (GPL: fetched and run, never part of this project); it solves with ``lap`` when installed. Each
  group then also says in how many frames ``sort2d``'s rows differ from the original's, ids included.
- ``rf-sort``, ``rf-bytetrack``, ``rf-ocsort``: roboflow ``trackers`` (the ``[peers]`` extra), their defaults.

Run: python -m benchmarks.real_speed [--original-sort ~/src/sort] [--repeats 3] [--groups MOT15 MOT17 MOT20]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import types  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.common import machine_line, pin_to_one_core  # noqa: E402
from sort3d_viz.descriptors import build_descriptors  # noqa: E402
from sort3d_viz.runner import lane_tracker, plan_source  # noqa: E402
from sort3d_viz.sources.motchallenge import MOTSequence  # noqa: E402
from tracker.sort2d import Sort2DModel  # noqa: E402
from tracker.tracker import Tracker  # noqa: E402
from tracker.view import View  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
GROUPS = {
    "MOT15": lambda: sorted((SHARED / "MOT15" / "train").glob("*/det/det.txt")),
    "MOT17": lambda: sorted((SHARED / "MOT17" / "train").glob("*-FRCNN/det/det.txt")),
    "MOT20": lambda: sorted((SHARED / "MOT20" / "test").glob("MOT20-07/det/det.txt")),
}


class Prepared:
    """One sequence's frames as every tracker takes them, made before timing."""

    def __init__(self, folder: Path) -> None:
        src = MOTSequence(folder)
        self.info = src.info
        sp = plan_source(src, "public", "auto")
        self.plan = sp
        size = (src.info.width, src.info.height)
        self.desc2d: list[np.ndarray] = []  # no depth: what the 2D trackers see
        self.desc: list[np.ndarray] = []
        self.views: list[View] = []
        self.boxes: list[np.ndarray] = []  # [x1, y1, x2, y2, score] for the original SORT
        for frame in src.frames():
            dets = frame.detections
            est = sp.depth.estimate(frame, dets)
            self.desc.append(build_descriptors(dets, est.z_range))
            self.desc2d.append(build_descriptors(dets, None))
            self.views.append(View(ground=est.ground, camera=est.camera, image_motion=frame.image_motion, image_size=size))
            self.boxes.append(np.ascontiguousarray(dets[:, :5]))
        self.frames = len(self.desc)


def original_sort(path: Path | None) -> Any:
    """``abewley/sort``'s module from a clone, with its plotting imports stubbed (they are for its demo)."""
    if path is None:
        return None
    for m in ("skimage", "skimage.io", "matplotlib", "matplotlib.pyplot", "matplotlib.patches"):
        sys.modules.setdefault(m, types.ModuleType(m))
    sys.modules["matplotlib"].use = lambda *a, **k: None  # type: ignore[attr-defined]
    sys.path.insert(0, str(Path(path).expanduser().resolve()))
    import sort  # noqa: PLC0415

    return sort


def runners(seqs: list[Prepared], sort_module: Any) -> dict[str, Callable[[], None]]:
    """Each tracker's whole pass over the group, as a function to time."""
    out: dict[str, Callable[[], None]] = {}

    def ours(name: str, with_depth: bool, make: Callable[[Any], Any] | None = None) -> Callable[[], None]:
        def run() -> None:
            for s in seqs:
                t = lane_tracker(s.plan, name, {}) if make is None else make(s)
                for k, (d, v) in enumerate(zip(s.desc if with_depth else s.desc2d, s.views)):
                    t.step(d, frame=k + 1, view=v)
        return run

    out["sort2d"] = ours("sort2d", False)
    out["sort2d (loop)"] = ours("sort2d", False, lambda s: Tracker(Sort2DModel(), name="sort2d"))
    out["depth"] = ours("depth", True)
    if sort_module is not None:
        def original() -> None:
            for s in seqs:
                sort_module.KalmanBoxTracker.count = 0
                mot = sort_module.Sort(max_age=1, min_hits=3, iou_threshold=0.3)
                for b in s.boxes:
                    mot.update(b)
        out["original SORT"] = original
    try:
        import supervision as sv
        import trackers
    except ImportError:
        return out
    inputs = [[sv.Detections(xyxy=b[:, :4].copy(), confidence=b[:, 4].copy()) for b in s.boxes] for s in seqs]
    for name, cls in (("rf-sort", "SORTTracker"), ("rf-bytetrack", "ByteTrackTracker"), ("rf-ocsort", "OCSORTTracker")):
        def peer(cls: str = cls) -> None:
            for s, dets in zip(seqs, inputs):
                t = getattr(trackers, cls)(frame_rate=s.info.fps)
                for d in dets:
                    t.update(d)
        out[name] = peer
    return out


def frames_unlike_original(seqs: list[Prepared], sort_module: Any) -> int:
    """Frames where ``sort2d`` reports other rows than the original SORT's ``update()``: ids compared as
    they are (not relabelled), boxes to 1e-9, in the original's order (newest track first)."""
    differ = 0
    for s in seqs:
        sort_module.KalmanBoxTracker.count = 0
        original = sort_module.Sort(max_age=1, min_hits=3, iou_threshold=0.3)
        ours = lane_tracker(s.plan, "sort2d", {})
        for k, (boxes, desc) in enumerate(zip(s.boxes, s.desc2d)):
            theirs = original.update(boxes)
            r = ours.step(desc, frame=k + 1)
            mine = np.column_stack([r.output_boxes[:, [0, 1, 3, 4]], r.output_ids]) if len(r.output_ids) else np.empty((0, 5))
            same = theirs.shape == mine.shape and np.array_equal(theirs[:, 4], mine[:, 4]) and np.allclose(theirs[:, :4], mine[:, :4], rtol=0, atol=1e-9)
            differ += not same
    return differ


def main(argv: list[str] | None = None, header: bool = True) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--original-sort", type=Path, default=os.environ.get("SORT3D_ORIGINAL_SORT"), help="a clone of abewley/sort")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--groups", nargs="+", default=list(GROUPS), choices=list(GROUPS))
    args = p.parse_args(argv)
    if not SHARED.is_dir():
        print(f"{SHARED}: not present (the real sequences come from ../shared/data)")
        return
    if header:
        print(machine_line())
        print(pin_to_one_core())
    sort_module = original_sort(args.original_sort)
    if sort_module is None:
        print("original SORT: not timed (give --original-sort DIR, a clone of abewley/sort)")
    print(f"best of {args.repeats} interleaved runs; frames per second of the update call alone")
    for group in args.groups:
        seqs = [Prepared(f.parent.parent) for f in GROUPS[group]()]
        if not seqs:
            continue
        frames = sum(s.frames for s in seqs)
        dets = sum(len(d) for s in seqs for d in s.desc) / max(frames, 1)
        run = runners(seqs, sort_module)
        best = {name: float("inf") for name in run}
        for _ in range(args.repeats):
            for name, fn in run.items():
                t0 = time.perf_counter()
                fn()
                best[name] = min(best[name], time.perf_counter() - t0)
        line = " | ".join(f"{name} {frames / t:,.0f}" for name, t in best.items())
        ratio = f"; sort2d / original SORT = {best['original SORT'] / best['sort2d']:.2f}x" if "original SORT" in best else ""
        print(f"{group} ({len(seqs)} sequences, {frames:,} frames, {dets:.1f} detections per frame): {line}{ratio}", flush=True)
        if sort_module is not None:
            print(f"  sort2d's rows differ from the original SORT's in {frames_unlike_original(seqs, sort_module):,} of {frames:,} frames"
                  " (ids as they are, boxes to 1e-9)", flush=True)


if __name__ == "__main__":
    main()
