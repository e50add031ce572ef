"""Where a run's time goes, per frame: reading, detection, depth, descriptors, tracking, recording.

Runs ``sort3d-viz run``'s pipeline on a sequence with frames (default PETS09-S2L1 from
../shared), with its own detections and with the shipped NanoDet; prints the median over repeats,
the resident memory every 100 frames (it must stay flat) and the recording's size per frame.
Run: python -m benchmarks.pipeline_split [SEQUENCE] [--repeats 3] [--frames N]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
from pathlib import Path

from benchmarks.common import machine_line
from sort3d_viz.sources.motchallenge import MOTSequence
from sort3d_viz.pipeline import STAGES, run_tracker
from sort3d_viz.recording import RecordingSink
from sort3d_viz.runner import plan

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "MOT15" / "train" / "PETS09-S2L1"


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def peak_rss_mb() -> float:
    """The process's peak resident memory so far."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6  # KiB on Linux


class Memory:
    """Samples resident memory every 100 frames."""

    def __init__(self) -> None:
        self.samples: list[tuple[int, float]] = []

    def on_frame(self, frame, desc, record) -> None:
        if frame.index % 100 == 0:
            self.samples.append((frame.index, rss_mb()))

    def close(self) -> None:
        pass


class Limited:
    def __init__(self, source: MOTSequence, n: int) -> None:
        self.source, self.n, self.info = source, n, source.info

    def frames(self):
        for f in self.source.frames():
            if f.index > self.n:
                return
            yield f


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sequence", nargs="?", type=Path, default=DEFAULT)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--frames", type=int, default=0, help="only the first N frames (0: all)")
    p.add_argument("--tracker", default="depth")
    args = p.parse_args()
    print(machine_line())
    for detector in ("public", "nanodet"):
        runs, sizes, memory = [], [], []
        for _ in range(args.repeats):
            src = MOTSequence(args.sequence)
            source = Limited(src, args.frames) if args.frames else src
            pl = plan(src, args.tracker, {}, detector, "auto")
            with tempfile.TemporaryDirectory() as tmp:
                rrd = Path(tmp) / "run.rrd"
                mem = Memory()
                # What `sort3d-viz run SEQ` does by default: a recording, no results file.
                s = run_tracker(source, pl.tracker, [RecordingSink(rrd, src.info, args.tracker), mem], pl.depth, pl.detector)
                sizes.append(rrd.stat().st_size / 1e6 / s.frames)
                memory = mem.samples
            runs.append(s)
        n = runs[0].frames
        med = {st: statistics.median(r.ms_per_frame(st) for r in runs) for st in STAGES}
        total = sum(med.values())
        print(f"\n{src.info.name}, {n} frames {src.info.width}x{src.info.height}, detector {detector}, depth {pl.depth.name}, tracker {args.tracker}; median of {args.repeats}")
        for st in STAGES:
            label = {"sinks": "recording", "scoring": "truth scoring"}.get(st, st)
            print(f"  {label:<18} {med[st]:8.2f} ms/frame  {100 * med[st] / total:5.1f} %")
        print(f"  {'total':<18} {total:8.2f} ms/frame  ({1000 / total:.0f} frames/s)")
        print(f"  recording size     {statistics.median(sizes):.3f} MB/frame")
        print("  resident memory    " + ", ".join(f"f{f}: {m:.0f} MB" for f, m in memory))
        print(f"  peak memory        {peak_rss_mb():.0f} MB (the process so far: every run above)")


if __name__ == "__main__":
    main()
