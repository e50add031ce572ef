"""Sparse association (candidate pairs, connected components) must decide exactly as the dense one."""

import numpy as np
import pytest

from tracker import assignment, costs, make_tracker

from .walkers import walking_descriptors
from tracker.assignment import gated_assignment, sort_assignment, sparse_sort_assignment


def _sparse_iou(rng, n_trk, n_det, density):
    iou = np.where(rng.random((n_trk, n_det)) < density, rng.uniform(0.0, 1.0, (n_trk, n_det)), 0.0)
    rows, cols = np.nonzero(iou)
    # Candidates may include pairs whose IoU is exactly zero.
    extra_r, extra_c = rng.integers(0, n_trk, 20), rng.integers(0, n_det, 20)
    keep = iou[extra_r, extra_c] == 0
    rows, cols = np.concatenate([rows, extra_r[keep]]), np.concatenate([cols, extra_c[keep]])
    return iou, rows, cols


@pytest.mark.parametrize("seed", range(20))
def test_sparse_association_equals_dense_when_tracks_outnumber_detections(seed):
    rng = np.random.default_rng(seed)
    n_trk = int(rng.integers(20, 80))
    n_det = int(rng.integers(5, n_trk + 1))
    iou, rows, cols = _sparse_iou(rng, n_trk, n_det, density=rng.uniform(0.005, 0.08))
    dense = sort_assignment(iou, 0.3)
    sparse = sparse_sort_assignment(iou.shape, rows, cols, iou[rows, cols], 0.3)
    assert sparse is not None
    order = np.argsort(dense.det_cols)
    np.testing.assert_array_equal(sparse.det_cols, dense.det_cols[order])
    np.testing.assert_array_equal(sparse.track_rows, dense.track_rows[order])
    np.testing.assert_array_equal(sparse.unmatched_dets, dense.unmatched_dets)
    np.testing.assert_array_equal(np.sort(sparse.unmatched_tracks), np.sort(dense.unmatched_tracks))


def test_sparse_association_defers_to_dense_where_leftover_order_is_the_solvers():
    rng = np.random.default_rng(0)
    iou, rows, cols = _sparse_iou(rng, 10, 30, density=0.2)
    assert (iou > 0.3).sum(axis=0).max() > 1  # a conflict, so the shortcut does not apply
    assert sparse_sort_assignment(iou.shape, rows, cols, iou[rows, cols], 0.3) is None


def test_sparse_shortcut_takes_the_unique_pairs_with_any_number_of_detections():
    iou = np.zeros((2, 5))
    iou[0, 3], iou[1, 1], iou[1, 4] = 0.8, 0.6, 0.1
    rows, cols = np.nonzero(iou)
    a = sparse_sort_assignment(iou.shape, rows, cols, iou[rows, cols], 0.3)
    dense = sort_assignment(iou, 0.3)
    np.testing.assert_array_equal(a.det_cols, [1, 3])
    np.testing.assert_array_equal(a.track_rows, [1, 0])
    np.testing.assert_array_equal(a.unmatched_dets, dense.unmatched_dets)


@pytest.mark.parametrize("seed", range(10))
def test_gated_assignment_per_component_equals_the_whole_matrix(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(150, 250)), int(rng.integers(150, 250))
    cost = rng.uniform(0, 1, (n, m))
    allowed = rng.random((n, m)) < 0.01
    sparse = gated_assignment(cost, allowed)
    monkeypatch.setattr(assignment, "SPARSE_PAIRS", n * m)
    dense = gated_assignment(cost, allowed)
    for field in ("track_rows", "det_cols", "unmatched_tracks", "unmatched_dets"):
        np.testing.assert_array_equal(getattr(sparse, field), getattr(dense, field), err_msg=field)


@pytest.mark.parametrize("name", ["depth", "iou3d", "euclid3d"])
def test_trackers_decide_the_same_with_sparse_and_dense_association(name, monkeypatch):
    frames = walking_descriptors(250, 30, seed=5)

    def run() -> list[np.ndarray]:
        t = make_tracker(name)
        return [np.column_stack([r.output_ids, r.output_boxes]) for r in (t.step(d) for d in frames)]

    sparse = run()
    monkeypatch.setattr(assignment, "SPARSE_PAIRS", 10**9)
    monkeypatch.setattr(costs, "SPARSE_PAIRS", 10**9)
    dense = run()
    assert sum(len(s) for s in sparse) > 2000
    for k, (s, d) in enumerate(zip(sparse, dense)):
        np.testing.assert_array_equal(s, d, err_msg=f"frame {k + 1}")
