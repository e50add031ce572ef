"""``sort2d``'s compiled kernels against their numpy references: equal to the last bit, NaN where they put NaN."""

import numpy as np
import pytest

from tracker import sort_kernels as K


def _columns(rng: np.random.Generator, n: int) -> np.ndarray:
    """Track columns as SORT keeps them: centres, areas and ratios of real boxes, velocities, positive blocks;
    a few with an area about to shrink below zero and one with a negative ``s r`` (its box is NaN)."""
    T = np.zeros((K.HEIGHT, n))
    T[0:2] = rng.uniform(0, 1920, (2, n))
    T[2] = rng.uniform(50, 40000, n)
    T[3] = rng.uniform(0.3, 0.6, n)
    T[4:7] = rng.normal(0, 5, (3, n))
    T[6, : n // 4] = -T[2, : n // 4] - rng.uniform(1, 10, n // 4)  # shrinking past zero: the clamp's case
    T[3, -1] = -0.4  # s r < 0
    T[8:12] = rng.uniform(1, 100, (4, n))
    T[12:15] = rng.uniform(0.1, 5, (3, n))
    T[16:19] = rng.uniform(0.01, 2, (3, n))
    return T


@pytest.mark.parametrize("n", [0, 1, 7, 40])
def test_predict_and_boxes_equal_the_reference_bit_for_bit(n):
    rng = np.random.default_rng(n)
    T = _columns(rng, n) if n else np.zeros((K.HEIGHT, 0))
    q = np.zeros((K.HEIGHT, 1))
    q[8:12, 0], q[16:19, 0] = rng.uniform(0, 10, 4), rng.uniform(0, 0.1, 3)
    ours, ref = T.copy(), T.copy()
    K.predict(ours, q)
    K.predict_reference(ref, q)
    np.testing.assert_array_equal(ours, ref)
    if n:
        assert (ours[6, : n // 4] == q[6, 0]).all()  # the shrinking areas' velocity was zeroed first
    boxes = K.box_rows(ours)
    np.testing.assert_array_equal(boxes, K.box_rows_reference(ref))
    assert np.isnan(boxes[[2, 5]]).all()
    if n:
        assert np.isnan(boxes[:, -1]).all()  # s r < 0: no box


@pytest.mark.parametrize("n, m", [(0, 3), (3, 0), (1, 1), (9, 6), (30, 45)])
def test_iou_block_equals_the_reference_bit_for_bit(n, m):
    rng = np.random.default_rng(10 * n + m)

    def boxes(k):
        lo = rng.uniform(0, 300, (2, k))
        return np.vstack([lo, lo + rng.uniform(5, 120, (2, k))])

    t, d = boxes(n), boxes(m)
    d[:, : m // 2] = t[:, : m // 2] if n >= m // 2 else d[:, : m // 2]  # identical boxes: IoU exactly 1
    ours = K.iou_rows(t, d)
    np.testing.assert_array_equal(ours, K.iou_rows_reference(t, d))
    assert ours.shape == (n, m) and ((ours >= 0) & (ours <= 1)).all()
    # a detection box given as a transposed view (how the step passes it) gives the same block
    rows = np.ascontiguousarray(d.T)
    np.testing.assert_array_equal(K.iou_rows(t, rows.T), ours)


def test_measurements_and_update_equal_the_reference_bit_for_bit():
    rng = np.random.default_rng(3)
    lo = rng.uniform(0, 1000, (12, 2))
    dets = np.column_stack([lo[:, 0], lo[:, 1], np.full(12, np.nan), lo[:, 0] + rng.uniform(10, 80, 12),
                            lo[:, 1] + rng.uniform(30, 200, 12), np.full(12, np.nan), rng.uniform(0.3, 1, 12)])
    z = K.measurements(dets)
    np.testing.assert_array_equal(z, K.measurements_reference(dets))
    T = _columns(rng, 20)
    r = np.array([[1.0], [1.0], [10.0], [0.01]])
    rows, cols = np.array([0, 3, 4, 11, 19]), np.array([5, 0, 11, 2, 7])
    ours, ref = T.copy(), T.copy()
    K.update(ours, rows, z, cols, r)
    K.update_reference(ref, rows, z, cols, r)
    np.testing.assert_array_equal(ours, ref)
    untouched = np.setdiff1d(np.arange(20), rows)
    np.testing.assert_array_equal(ours[:, untouched], T[:, untouched])
    assert not np.array_equal(ours[:, rows], T[:, rows])
