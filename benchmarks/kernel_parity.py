"""The depth step on its compiled kernels against their numpy references, whole sequences: same rows, and how fast.

Each sequence runs the default ``depth`` tracker twice as ``sort3d-viz run`` feeds it (public detections,
the geometry depth, the sequence's image motion), once on the kernels and once inside
``tracker.kernels.references()``; it prints whether the MOTChallenge rows are byte-identical, how many
frames' records differ (ids, indices and flags exactly, floats beyond 1e-9 relative), and each side's
frames per second of the step (one core, one BLAS thread). ``tests/test_pair_kernels.py`` checks the
first frames of the same sequences.

Run: python -m benchmarks.kernel_parity [SEQUENCE_FOLDER ...]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads

import dataclasses  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from contextlib import nullcontext  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.common import machine_line, pin_to_one_core  # noqa: E402
from sort3d_viz.descriptors import build_descriptors  # noqa: E402
from sort3d_viz.runner import lane_tracker, plan_source  # noqa: E402
from sort3d_viz.sources.motchallenge import MOTSequence  # noqa: E402
from sort3d_viz.sources.results import result_rows  # noqa: E402
from tracker import StepRecord, kernels  # noqa: E402
from tracker.boxes import IMAGE_BOX  # noqa: E402
from tracker.view import View  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
#: the sequences the issue names (a still camera, gmc.txt's image motion, a crowd, dancers) and a walking camera
SEQUENCES = ("MOT15/train/PETS09-S2L1", "MOT17/train/MOT17-09-FRCNN", "MOT20/test/MOT20-07", "DanceTrack/val/dancetrack0004",
             "MOT15/train/ETH-Pedcross2", "MOT17/train/MOT17-05-FRCNN", "DanceTrack/val/dancetrack0081")


def run_sequence(folder: Path, reference: bool, frames: int | None = None) -> tuple[list[StepRecord], list[str], float]:
    """The default tracker over ``folder`` (its first ``frames`` frames): records, results rows, seconds in ``step``."""
    src = MOTSequence(folder)
    plan = plan_source(src, "public", "auto")
    tracker = lane_tracker(plan, "depth", {})
    size = (src.info.width, src.info.height)
    records: list[StepRecord] = []
    rows: list[str] = []
    spent = 0.0
    with kernels.references() if reference else nullcontext():
        for frame in src.frames():
            if frames is not None and frame.index > frames:
                break
            est = plan.depth.estimate(frame, frame.detections)
            view = View(ground=est.ground, camera=est.camera, image_motion=frame.image_motion, image_size=size)
            desc = build_descriptors(frame.detections, est.z_range)
            t0 = time.perf_counter()
            r = tracker.step(desc, frame=frame.index, view=view)
            spent += time.perf_counter() - t0
            records.append(r)
            rows += result_rows(frame.index, r.output_ids, r.output_boxes[:, IMAGE_BOX], r.output_scores)
    return records, rows, spent


def record_differences(a: StepRecord | object, b: StepRecord | object) -> list[str]:
    """The fields in which two records (or stage records) differ: ids, indices and flags exactly, floats to 1e-9
    relative (1e-9 absolute near zero), NaN equal to NaN."""
    out = []
    for f in dataclasses.fields(a):  # type: ignore[arg-type]
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name in ("stages", "deaths"):
            if len(x) != len(y):
                out.append(f.name)
            else:
                out += [f"{f.name}.{d}" for s, t in zip(x, y) for d in record_differences(s, t)]
        elif x is None or isinstance(x, (int, float, str, tuple)):
            if x != y:
                out.append(f.name)
        elif isinstance(x, dict):
            if x.keys() != y.keys() or not np.allclose(list(x.values()), list(y.values()), rtol=1e-9, atol=1e-9, equal_nan=True):
                out.append(f.name)
        else:
            x, y = np.asarray(x), np.asarray(y)
            if x.shape != y.shape or x.dtype != y.dtype:
                out.append(f.name)
            elif x.dtype.kind == "f":
                if not np.allclose(x, y, rtol=1e-9, atol=1e-9, equal_nan=True):
                    out.append(f.name)
            elif not np.array_equal(x, y):
                out.append(f.name)
    return out


def main(argv: list[str] | None = None) -> None:
    folders = [Path(a) for a in (argv if argv is not None else sys.argv[1:])] or [SHARED / s for s in SEQUENCES]
    print(machine_line())
    print(pin_to_one_core())
    present = [f for f in folders if f.is_dir()]
    if present:  # compile (or load from numba's cache) every kernel before the clock runs
        run_sequence(present[0], reference=False, frames=50)
    print("| sequence | frames | rows | rows byte-identical | frames whose records differ | kernels, frames/s | references, frames/s |")
    print("|---|---|---|---|---|---|---|")
    for folder in folders:
        if not folder.is_dir():
            print(f"| {folder} | not present | | | | | |")
            continue
        ours, ours_rows, t_ours = run_sequence(folder, reference=False)
        ref, ref_rows, t_ref = run_sequence(folder, reference=True)
        differ = sum(bool(record_differences(a, b)) for a, b in zip(ours, ref)) + abs(len(ours) - len(ref))
        same = "yes" if "\n".join(ours_rows) == "\n".join(ref_rows) else "**no**"
        print(f"| {folder.name} | {len(ours)} | {len(ours_rows)} | {same} | {differ} | {len(ours) / t_ours:,.0f} | {len(ref) / t_ref:,.0f} |", flush=True)


if __name__ == "__main__":
    main()
