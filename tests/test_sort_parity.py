"""``sort2d`` must output exactly what the original SORT outputs, row for row, ids included.

The reference (``benchmarks/filterpy_sort.py``) follows the original's code path: one filterpy
filter per track, its ``associate_detections_to_trackers`` (shortcut, solver, rejection of pairs
below the threshold, never-assigned detections first) and its ``update`` (births in that order).
Like the original it solves with ``lap`` when installed, else scipy; both are checked.
"""

import numpy as np
import pytest

from benchmarks.filterpy_sort import FilterpySort
from sort3d_viz.descriptors import build_descriptors
from sort3d_viz.sources.motchallenge import MOTSequence
from sort3d_viz.sources.synthetic import SyntheticSource
from tracker import assignment, make_tracker

from .walkers import crossing_boxes


SOLVERS = ["scipy"] + (["lap"] if assignment.SORT_SOLVER == "lap" else [])


@pytest.fixture(params=SOLVERS)
def solver(request, monkeypatch):
    """Each solver the original SORT could use here, for both sides."""
    monkeypatch.setattr(assignment, "SORT_SOLVER", request.param)
    return request.param


def _compare(frames_dets, solver="scipy"):
    ours, ref = make_tracker("sort2d"), FilterpySort(solver=solver)
    rows = 0
    for k, dets in enumerate(frames_dets, 1):
        rec = ours.step(build_descriptors(dets, None), frame=k)
        expected = ref.update(dets)
        got = np.column_stack([rec.output_boxes[:, [0, 1, 3, 4]], rec.output_ids])
        assert got.shape == expected.shape, f"frame {k}"
        np.testing.assert_array_equal(got[:, 4], expected[:, 4], err_msg=f"frame {k}: ids")
        np.testing.assert_allclose(got[:, :4], expected[:, :4], atol=1e-9, rtol=0, err_msg=f"frame {k}: boxes")
        rows += len(got)
    return rows


def test_sort2d_equals_the_per_track_loop_on_a_synthetic_crowd(solver):
    src = SyntheticSource("crowd", seed=1)
    assert _compare([f.detections for f in src.frames()], solver) > 500


@pytest.mark.parametrize("seq", ["PETS09-S2L1", "TUD-Campus", "TUD-Stadtmitte", "ETH-Sunnyday", "ETH-Pedcross2", "ADL-Rundle-6", "KITTI-13"])
def test_sort2d_equals_the_original_on_mot15_ids_included(seq, solver, shared):
    folder = shared("data", "MOT15", "train", seq)
    src = MOTSequence(folder)
    dets = [f.detections for f in src.frames()]
    # The original SORT runs frames 1..last frame with a detection.
    last = max(k for k, d in enumerate(dets, 1) if len(d)) if any(len(d) for d in dets) else 0
    assert _compare(dets[:last], solver) > 100


def test_sort2d_equals_the_per_track_loop_with_hundreds_of_crossing_boxes(solver):
    # Far above SPARSE_PAIRS: association runs on the overlapping pairs only and must still be SORT's.
    assert _compare(crossing_boxes(300, 40, seed=3), solver) > 8000
