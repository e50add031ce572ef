"""A long run with recording: is resident memory flat, and how big is the recording per frame?

Chains the synthetic crowd scene, seed after seed, into one stream of ``--frames`` frames (people
keep arriving and leaving, so ids keep growing), tracks it with ``depth`` into a recording with
frames and depth maps, as ``sort3d-viz run`` does, and samples resident memory every 1,000 frames.
Prints the memory curve, its spread after the first sample, and the recording's size per frame.
Run: python -m benchmarks.long_run [--frames 20000] [--no-images]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from benchmarks.common import machine_line
from sort3d_viz.sink import Sink
from sort3d_viz.pipeline import run_tracker
from sort3d_viz.recording import RecordingOptions, RecordingSink
from sort3d_viz.runner import plan
from sort3d_viz.sources.frames import EVERYTHING, Frame, FrameNeeds, Offers
from sort3d_viz.sources.synthetic import SyntheticSource

_IDS_PER_SCENE = 1000


class ChainedCrowd:
    """The crowd scene with seeds 0, 1, 2, ... back to back, renumbered into one sequence of ``frames`` frames."""

    def __init__(self, frames: int) -> None:
        first = SyntheticSource("crowd")
        self.scene_length = first.info.length
        self.info = dataclasses.replace(first.info, name="synthetic-long-crowd", length=frames)
        self.total = frames

    @property
    def offers(self) -> Offers:
        return Offers(detections=True, images=True, depth="gt", truth=True)

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:
        done, seed = 0, 0
        while done < self.total:
            for f in SyntheticSource("crowd", seed=seed).frames():
                done += 1
                truth = dataclasses.replace(f.truth, ids=f.truth.ids + _IDS_PER_SCENE * seed) if f.truth is not None else None
                yield dataclasses.replace(f, index=done, truth=truth)
                if done == self.total:
                    return
            seed += 1


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


class MemoryCurve(Sink):
    """A sink that samples resident memory every ``every`` frames, and every ``often`` frames in between
    for the lowest and highest of each stretch (a single sample may land on a batch being sent)."""

    def __init__(self, every: int = 1000, often: int = 50) -> None:
        self.every, self.often, self.samples, self.began = every, often, [], time.perf_counter()
        self._low, self._high = float("inf"), 0.0

    def on_frame(self, frame: Frame, desc, record) -> None:
        if frame.index % self.often == self.often // 2:  # between two batches of 50 or 200 frames
            m = rss_mb()
            self._low, self._high = min(self._low, m), max(self._high, m)
        if frame.index % self.every == 0:
            self.samples.append((frame.index, rss_mb(), time.perf_counter() - self.began, self._low, self._high))
            print(f"  frame {frame.index:>6}: {self.samples[-1][1]:7.1f} MB resident (last {self.every} frames: {self._low:.1f} .. {self._high:.1f}), "
                  f"{self.samples[-1][2]:6.0f} s", flush=True)
            self._low, self._high = float("inf"), 0.0

    def close(self, outcome: str = "done") -> None:
        pass


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=20_000)
    p.add_argument("--no-images", action="store_true", help="leave frames and depth maps out of the recording")
    p.add_argument("--keep", type=Path, default=None, help="keep the recording here")
    args = p.parse_args()
    print(machine_line())
    source = ChainedCrowd(args.frames)
    pl = plan(source, "depth", {})
    options = RecordingOptions(log_images=not args.no_images, log_depth=not args.no_images)
    curve = MemoryCurve()
    with tempfile.TemporaryDirectory() as tmp:
        rrd = args.keep or Path(tmp) / "long.rrd"
        print(f"{args.frames} frames of the chained crowd scene, depth tracker, recording {'without' if args.no_images else 'with'} frames and depth maps")
        summary = run_tracker(source, pl.tracker, [RecordingSink(rrd, source.info, "depth", options), curve], pl.depth, pl.detector)
        size = rrd.stat().st_size
    mem = [m for _, m, *_ in curve.samples]
    later = mem[1:] or mem
    spread = (max(later) - min(later)) / min(later) * 100 if later else 0.0
    lows = [low for *_, low, _ in curve.samples[1:]] or [float("nan")]
    low_spread = (max(lows) - min(lows)) / min(lows) * 100
    print(f"tracks: {summary.tracks}, frames: {summary.frames}, {summary.frames / curve.samples[-1][2]:.0f} frames/s" if curve.samples else "")
    print(f"resident memory from frame {curve.samples[1][0] if len(curve.samples) > 1 else '-'}: {min(later):.1f} .. {max(later):.1f} MB, spread {spread:.1f} % (flat: within 10 %)")
    print(f"lowest resident memory of each 1,000 frames from there: {min(lows):.1f} .. {max(lows):.1f} MB, spread {low_spread:.1f} %")
    print(f"recording: {size / 1e6:.1f} MB, {size / 1e6 / max(summary.frames, 1):.3f} MB per frame (budget 0.3)")


if __name__ == "__main__":
    main()
