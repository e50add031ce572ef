"""What recording costs: logging ms per frame and MB per 100 frames, with and without frames/depth.

Frames are rendered first (not timed), then the same tracker records are logged into a fresh
``.rrd``; the time of ``RecordingSink.on_frame`` + ``close`` is the logging cost.
Run: python -m benchmarks.recording_cost [--scenario crowd] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.common import machine_line
from sort3d_viz.depth import MapDepth
from sort3d_viz.descriptors import build_descriptors
from sort3d_viz.recording import RecordingOptions, RecordingSink
from sort3d_viz.sources.synthetic import SyntheticSource
from tracker import make_tracker


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="crowd")
    p.add_argument("--tracker", default="depth")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    src = SyntheticSource(args.scenario)
    frames = list(src.frames())
    tracker = make_tracker(args.tracker)
    t0 = time.perf_counter()
    items = []
    for f in frames:
        d = build_descriptors(f.detections, MapDepth("gt").estimate(f, f.detections).z_range)
        items.append((f, d, tracker.step(d, frame=f.index)))
    track_ms = (time.perf_counter() - t0) / len(frames) * 1e3
    print(machine_line())
    print(f"{args.scenario}: {len(frames)} frames {src.info.width}x{src.info.height}, tracker {args.tracker}; "
          f"descriptors + tracking {track_ms:.2f} ms/frame; median of {args.repeats} runs")
    print(f"{'recording':>22} | {'ms/frame':>8} | {'MB/100 frames':>13}")
    for label, opts in (
        ("frames + depth", RecordingOptions()),
        ("depth, no frames", RecordingOptions(log_images=False)),
        ("no frames, no depth", RecordingOptions(log_images=False, log_depth=False)),
    ):
        times, size = [], 0.0
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "bench.rrd"
                sink = RecordingSink(path, src.info, args.tracker, opts)
                start = time.perf_counter()
                for f, d, r in items:
                    sink.on_frame(f, d, r)
                sink.close()
                times.append((time.perf_counter() - start) / len(items))
                size = path.stat().st_size / 1e6 / len(items) * 100
        print(f"{label:>22} | {statistics.median(times) * 1e3:8.2f} | {size:13.2f}")


if __name__ == "__main__":
    main()
