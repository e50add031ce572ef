"""Whole runs, start to finish of the frames: with the recording (as ``sort3d-viz run SEQ --no-images``), the same
run without it, and as a ``sweep`` or ``bench`` job runs it (the results file only, no event analysis: TrackEval
scores the rows), frames/s per core and what the recording costs.

Each sequence runs the way a sweep job runs it (``sort3d_viz.bench``: the sequence's plan, public detections,
its depth and image motion, a results file), with a ``RecordingSink`` without frames or depth maps beside the
results, without it (the event analysis kept, so the ratio is the recording's own cost), and as the job; the
three take turns, best of ``--repeats``. Reading the detections is timed (it is part of a run); opening the
sequence and TrackEval's scoring are not. One core, one BLAS thread.
Run: python -m benchmarks.whole_run [--tracker depth] [--repeats 3] [FOLDER ...]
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


#: the three ways a sequence runs: (recorded, analysed)
KINDS = {"recorded": (True, True), "not recorded": (False, True), "sweep job": (False, False)}


def one_run(folder: Path, tracker: str, record: bool, out: Path, analyse: bool = True) -> tuple[int, float]:
    """Frames and seconds of one whole run of ``folder``, with or without the recording and the event analysis."""
    src = MOTSequence(folder)
    p = plan(src, tracker, {}, "auto", "auto")
    sinks: list = [ResultsWriter(out / f"{folder.name}.txt", p.results_format, src.info.camera)]
    if record:
        options = RecordingOptions(log_images=False, log_depth=False)
        sinks.append(RecordingSink(out / f"{folder.name}.rrd", src.info, tracker, options))
    t = time.perf_counter()
    summary = run_tracker(src, p.tracker, sinks, p.depth, p.detector, analyse=analyse)
    return summary.frames, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", help="sequence folders or folders of them (default: DanceTrack val, MOT17 train)")
    ap.add_argument("--tracker", default="depth")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each kind per sequence, the best kept (with two, a ratio moves by about 0.15 on this VM)")
    args = ap.parse_args()
    print(machine_line())
    print(pin_to_one_core())
    seqs = sequences(args.folders)
    if not seqs:
        raise SystemExit("no sequences found (a folder with det/det.txt, or ../shared/data)")
    with tempfile.TemporaryDirectory() as tmp:
        one_run(seqs[0], args.tracker, True, Path(tmp))  # compiles or loads the kernels once, outside the timings
        print("| sequence | frames | recorded, frames/s | not recorded, frames/s | recorded / not | sweep job, frames/s |")
        print("|---|---|---|---|---|---|")
        totals = dict.fromkeys(KINDS, 0.0)
        total_frames = 0
        for folder in seqs:
            best = dict.fromkeys(KINDS, float("inf"))
            for _ in range(args.repeats):
                for kind, (record, analyse) in KINDS.items():
                    frames, s = one_run(folder, args.tracker, record, Path(tmp), analyse)
                    best[kind] = min(best[kind], s)
            total_frames += frames
            for kind in best:
                totals[kind] += best[kind]
            print(f"| {folder.name} | {frames} | {frames / best['recorded']:,.0f} | {frames / best['not recorded']:,.0f} "
                  f"| {best['recorded'] / best['not recorded']:.2f}x | {frames / best['sweep job']:,.0f} |")
        print(f"| all {len(seqs)} | {total_frames} | {total_frames / totals['recorded']:,.0f} | {total_frames / totals['not recorded']:,.0f} "
              f"| {totals['recorded'] / totals['not recorded']:.2f}x | {total_frames / totals['sweep job']:,.0f} |")


if __name__ == "__main__":
    main()
