"""Where a run's time goes, per frame: reading, detection, depth, descriptors, tracking, recording.

Runs ``sort3d-viz run``'s pipeline on a sequence with frames (default PETS09-S2L1 from
../shared), with its own detections and with the shipped NanoDet, and with ``--hd`` also on its
frames scaled to 1920x1080 and written to an MP4 first (a 1080p video, NanoDet); prints the median
over repeats, the resident memory every 100 frames (it must stay flat) and the recording's size
per frame. With images, reading, detection and depth run a frame ahead in a second thread, so the
frames/s is the wall time's, not the stages' sum.
Run: python -m benchmarks.pipeline_split [SEQUENCE] [--repeats 3] [--frames N] [--hd]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

import cv2

from benchmarks.common import machine_line
from sort3d_viz.sink import Sink
from sort3d_viz.sources.frames import EVERYTHING
from sort3d_viz.sources.motchallenge import MOTSequence
from sort3d_viz.sources.video import VideoSource
from sort3d_viz.pipeline import AHEAD_STAGES, STAGES, run_tracker
from sort3d_viz.recording import RecordingSink
from sort3d_viz.runner import plan

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "data" / "MOT15" / "train" / "PETS09-S2L1"


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def peak_rss_mb() -> float:
    """The process's peak resident memory so far."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6  # KiB on Linux


class Memory(Sink):
    """Samples resident memory every 100 frames."""

    def __init__(self) -> None:
        self.samples: list[tuple[int, float]] = []

    def on_frame(self, frame, desc, record) -> None:
        if frame.index % 100 == 0:
            self.samples.append((frame.index, rss_mb()))

    def close(self, outcome: str = "done") -> None:
        pass


class Limited:
    def __init__(self, source: MOTSequence, n: int) -> None:
        self.source, self.n, self.info = source, n, source.info

    @property
    def offers(self):
        return self.source.offers

    def frames(self, needs=EVERYTHING):
        for f in self.source.frames(needs):
            if f.index > self.n:
                return
            yield f


def hd_video(seq: MOTSequence, n: int, folder: Path) -> Path:
    """The sequence's first ``n`` frames (0: all) scaled to 1920x1080, as an MP4 (not timed)."""
    path = folder / f"{seq.info.name}-1080p.mp4"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), seq.info.fps, (1920, 1080))
    for f in seq.frames():
        if n and f.index > n:
            break
        out.write(cv2.cvtColor(cv2.resize(f.image, (1920, 1080), interpolation=cv2.INTER_LINEAR), cv2.COLOR_RGB2BGR))
    out.release()
    return path


def report(runs: list, walls: list[float], sizes: list[float], memory: list, title: str) -> None:
    n = runs[0].frames
    med = {st: statistics.median(r.ms_per_frame(st) for r in runs) for st in STAGES}
    waited = statistics.median(1000 * r.timings.get("waited", 0.0) / n for r in runs)
    wall = statistics.median(walls) * 1000 / n
    ahead = runs[0].overlapped
    print(f"\n{title}; median of {len(runs)}" + ("; read, detect, depth and descriptors ran a frame ahead in a second thread" if ahead else ""))
    for st in STAGES:
        label = {"sinks": "recording", "scoring": "truth scoring"}.get(st, st)
        where = " (ahead)" if ahead and st in AHEAD_STAGES else ""
        print(f"  {label + where:<22} {med[st]:8.2f} ms/frame  {100 * med[st] / wall:5.1f} % of the wall time")
    if ahead:
        print(f"  {'waiting for a frame':<22} {waited:8.2f} ms/frame")
    print(f"  {'wall':<22} {wall:8.2f} ms/frame  ({1000 / wall:.1f} frames/s)")
    print(f"  recording size         {statistics.median(sizes):.3f} MB/frame")
    print("  resident memory        " + ", ".join(f"f{f}: {m:.0f} MB" for f, m in memory))
    print(f"  peak memory            {peak_rss_mb():.0f} MB (the process so far: every run above)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sequence", nargs="?", type=Path, default=DEFAULT)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--frames", type=int, default=0, help="only the first N frames (0: all)")
    p.add_argument("--tracker", default="depth")
    p.add_argument("--hd", action="store_true", help="also the frames at 1920x1080, as an MP4, with NanoDet")
    args = p.parse_args()
    print(machine_line())
    with tempfile.TemporaryDirectory() as videos:
        configs = [("public", None), ("nanodet", None)]
        if args.hd:
            configs.append(("nanodet", hd_video(MOTSequence(args.sequence), args.frames, Path(videos))))
        for detector, video in configs:
            runs, walls, sizes, memory = [], [], [], []
            for _ in range(args.repeats):
                src = VideoSource(video) if video is not None else MOTSequence(args.sequence)
                source = Limited(src, args.frames) if args.frames and video is None else src
                pl = plan(src, args.tracker, {}, detector, "geometry" if video is not None else "auto")
                with tempfile.TemporaryDirectory() as tmp:
                    rrd = Path(tmp) / "run.rrd"
                    mem = Memory()
                    # What `sort3d-viz run SEQ` does by default: a recording, no results file.
                    t = time.perf_counter()
                    s = run_tracker(source, pl.tracker, [RecordingSink(rrd, src.info, args.tracker), mem], pl.depth, pl.detector)
                    walls.append(time.perf_counter() - t)
                    sizes.append(rrd.stat().st_size / 1e6 / s.frames)
                    memory = mem.samples
                runs.append(s)
            title = (f"{src.info.name}, {runs[0].frames} frames {src.info.width}x{src.info.height}, detector {detector}, "
                     f"depth {pl.depth.name}, tracker {args.tracker}")
            report(runs, walls, sizes, memory, title)


if __name__ == "__main__":
    main()
