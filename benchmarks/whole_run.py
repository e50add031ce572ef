"""Whole runs, start to finish of the frames: with the recording (as ``sort3d-viz run SEQ --no-images``) and without
it (as a ``sweep`` or ``bench`` job: the results file only), frames/s per core and what the recording costs.

Each sequence runs the way a sweep job runs it (``sort3d_viz.bench``: the sequence's plan, public detections,
its depth and image motion, a results file), once with a ``RecordingSink`` without frames or depth maps beside
the results and once without; the two take turns, best of ``--repeats``. Reading the detections is timed (it
is part of a run); opening the sequence and TrackEval's scoring are not. One core, one BLAS thread.
Run: python -m benchmarks.whole_run [--tracker depth] [--repeats 2] [FOLDER ...]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from benchmarks.common import machine_line, pin_to_one_core  # noqa: E402
from sort3d_viz.pipeline import run_tracker  # noqa: E402
from sort3d_viz.recording import RecordingOptions, RecordingSink  # noqa: E402
from sort3d_viz.results_writer import ResultsWriter  # noqa: E402
from sort3d_viz.runner import plan  # noqa: E402
from sort3d_viz.sources.motchallenge import MOTSequence  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
#: the groups issue 23 names: DanceTrack val (9 here) and MOT17 FRCNN train (4)
GROUPS = ("DanceTrack/val", "MOT17/train")


def sequences(folders: list[str]) -> list[Path]:
    """Every MOTChallenge sequence (a folder with det/det.txt) in ``folders``, or in the default groups."""
    roots = [Path(f) for f in folders] or [SHARED / g for g in GROUPS]
    found: list[Path] = []
    for root in roots:
        found += [root] if (root / "det" / "det.txt").is_file() else sorted(p.parent.parent for p in root.glob("*/det/det.txt"))
    return found


def one_run(folder: Path, tracker: str, record: bool, out: Path) -> tuple[int, float]:
    """Frames and seconds of one whole run of ``folder``, with or without the recording."""
    src = MOTSequence(folder)
    p = plan(src, tracker, {}, "auto", "auto")
    sinks: list = [ResultsWriter(out / f"{folder.name}.txt", p.results_format, src.info.camera)]
    if record:
        options = RecordingOptions(log_images=False, log_depth=False)
        sinks.append(RecordingSink(out / f"{folder.name}.rrd", src.info, tracker, options))
    t = time.perf_counter()
    summary = run_tracker(src, p.tracker, sinks, p.depth, p.detector)
    return summary.frames, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", help="sequence folders or folders of them (default: DanceTrack val, MOT17 train)")
    ap.add_argument("--tracker", default="depth")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    print(machine_line())
    print(pin_to_one_core())
    seqs = sequences(args.folders)
    if not seqs:
        raise SystemExit("no sequences found (a folder with det/det.txt, or ../shared/data)")
    with tempfile.TemporaryDirectory() as tmp:
        one_run(seqs[0], args.tracker, True, Path(tmp))  # compiles or loads the kernels once, outside the timings
        print(f"| sequence | frames | recorded, frames/s | not recorded, frames/s | recorded / not |")
        print("|---|---|---|---|---|")
        totals = {True: 0.0, False: 0.0}
        total_frames = 0
        for folder in seqs:
            best = {True: float("inf"), False: float("inf")}
            for _ in range(args.repeats):
                for record in (True, False):
                    frames, s = one_run(folder, args.tracker, record, Path(tmp))
                    best[record] = min(best[record], s)
            total_frames += frames
            for record in best:
                totals[record] += best[record]
            print(f"| {folder.name} | {frames} | {frames / best[True]:,.0f} | {frames / best[False]:,.0f} | {best[True] / best[False]:.2f}x |")
        print(f"| all {len(seqs)} | {total_frames} | {total_frames / totals[True]:,.0f} | {total_frames / totals[False]:,.0f} "
              f"| {totals[True] / totals[False]:.2f}x |")


if __name__ == "__main__":
    main()
