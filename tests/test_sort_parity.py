"""``sort2d`` must output exactly what the original SORT outputs, row for row, ids included.

``sort2d`` runs a fused step (``tracker/sort_fused.py``); the shared loop with the same model
(``Tracker(Sort2DModel())``) must give the very same records, field for field, so both are checked.

The reference (``benchmarks/filterpy_sort.py``) follows the original's code path: one filterpy
filter per track, its ``associate_detections_to_trackers`` (shortcut, solver, rejection of pairs
below the threshold, never-assigned detections first) and its ``update`` (births in that order).
Like the original it solves with ``lap`` when installed, else scipy; both are checked.
"""

import dataclasses

import numpy as np
import pytest

from benchmarks.filterpy_sort import FilterpySort
from sort3d_viz.descriptors import build_descriptors
from sort3d_viz.sources.motchallenge import MOTSequence
from sort3d_viz.sources.synthetic import SyntheticSource
from tracker import assignment, make_tracker
from tracker.sort2d import Sort2DModel
from tracker.sort_fused import FusedSortTracker
from tracker.tracker import Tracker

from .walkers import crossing_boxes


SOLVERS = ["scipy"] + (["lap"] if assignment.SORT_SOLVER == "lap" else [])


@pytest.fixture(params=SOLVERS)
def solver(request, monkeypatch):
    """Each solver the original SORT could use here, for both sides."""
    monkeypatch.setattr(assignment, "SORT_SOLVER", request.param)
    return request.param


def _same_records(a, b, where: str) -> None:
    """Every field of two records equal: ids, indices and flags exactly, floats to rounding."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "stages":
            assert len(x) == len(y), where
            for s, t in zip(x, y):
                _same_records(s, t, f"{where} stage")
        elif x is None or isinstance(x, (int, str, tuple, dict)):
            assert x == y, f"{where}: {f.name}"
        else:
            x, y = np.asarray(x), np.asarray(y)
            assert x.shape == y.shape and x.dtype == y.dtype, f"{where}: {f.name} {x.shape} {x.dtype} vs {y.shape} {y.dtype}"
            if x.dtype.kind == "f":
                np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-6, equal_nan=True, err_msg=f"{where}: {f.name}")
            else:
                np.testing.assert_array_equal(x, y, err_msg=f"{where}: {f.name}")


def _compare(frames_dets, solver="scipy"):
    ours, ref, loop = make_tracker("sort2d"), FilterpySort(solver=solver), Tracker(Sort2DModel(), name="sort2d")
    assert isinstance(ours, FusedSortTracker)
    rows = 0
    for k, dets in enumerate(frames_dets, 1):
        desc = build_descriptors(dets, None)
        rec = ours.step(desc, frame=k)
        _same_records(rec, loop.step(desc, frame=k), f"frame {k}")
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


def test_a_swapped_filter_runs_the_shared_loop_and_the_fused_state_reads_as_the_loops():
    from benchmarks.filterpy_filter import PerTrackFilterpy

    assert type(make_tracker("sort2d", kalman_filter=PerTrackFilterpy())) is Tracker
    fused, loop = make_tracker("sort2d"), Tracker(Sort2DModel())
    for dets in crossing_boxes(12, 15, seed=5):
        desc = build_descriptors(dets, None)
        fused.step(desc), loop.step(desc)
    np.testing.assert_allclose(fused.x, loop.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fused.P, loop.P, rtol=1e-9, atol=1e-9)
    for name in ("ids", "age", "hits", "hit_streak", "time_since_update", "confirmed"):
        np.testing.assert_array_equal(getattr(fused.counters, name), getattr(loop.counters, name), err_msg=name)
    fused.reset()
    assert len(fused.ids) == 0 and fused.step(build_descriptors(crossing_boxes(3, 1, seed=1)[0], None)).births.tolist()[:1] == [1]


def test_the_fused_step_refuses_a_model_it_does_not_reproduce():
    model = Sort2DModel()
    coupled = dataclasses.replace(model.motion, Q=model.motion.Q + 0.1)  # Q no longer diagonal
    model.motion = coupled
    with pytest.raises(ValueError, match="diagonal Q"):
        FusedSortTracker(model)


def test_a_track_whose_prediction_has_no_box_dies_the_same_way_in_the_fused_step_and_the_loop():
    """A track whose state gives no box (``s r < 0``) is removed as ``invalid_prediction`` before association,
    by both steps, and the others go on the same; the fused step's kernel reports it, the loop finds it."""
    ours, loop = make_tracker("sort2d"), Tracker(Sort2DModel(), name="sort2d")
    boxes = np.array([[10.0, 10.0, 40.0, 90.0, 0.9], [200.0, 20.0, 240.0, 110.0, 0.8], [400.0, 30.0, 430.0, 100.0, 0.7]])
    for k in range(1, 4):
        desc = build_descriptors(boxes + [2.0 * k, 0, 2.0 * k, 0, 0], None)
        _same_records(ours.step(desc, frame=k), loop.step(desc, frame=k), f"frame {k}")
    # the second track's aspect turned negative: no box can be drawn from its state
    ours._cols[3, 1] = -0.5
    x = loop.x
    x[1, 3] = -0.5
    loop.x = x
    desc = build_descriptors(boxes + [8.0, 0, 8.0, 0, 0], None)
    a, b = ours.step(desc, frame=4), loop.step(desc, frame=4)
    _same_records(a, b, "frame 4")
    assert [(d.track_id, d.reason) for d in a.deaths] == [(2, "invalid_prediction")]
    assert a.predicted_ids.tolist() == [1, 3] and np.isfinite(a.predicted_boxes[:, [0, 1, 3, 4]]).all()
    assert a.births.tolist() == [4]  # its detection starts a new track
