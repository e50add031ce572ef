"""Properties of the affinity functions."""

import numpy as np

from tracker.costs import depth_consistency, iou_2d, iou_3d


def _random_boxes(rng, n):
    lo = rng.uniform(0, 100, (n, 3))
    return np.concatenate([lo, lo + rng.uniform(1, 40, (n, 3))], axis=1)


def test_iou3d_is_one_for_identical_and_zero_for_disjoint_boxes():
    b = np.array([[0, 0, 0, 2, 2, 2.0]])
    assert iou_3d(b, b)[0, 0] == 1.0
    far = np.array([[3, 3, 3, 4, 4, 4.0]])
    assert iou_3d(b, far)[0, 0] == 0.0
    # Overlapping in the image but at another depth: zero in 3D, one in 2D.
    behind = np.array([[0, 0, 5, 2, 2, 7.0]])
    assert iou_3d(b, behind)[0, 0] == 0.0
    assert iou_2d(b[:, [0, 1, 3, 4]], behind[:, [0, 1, 3, 4]])[0, 0] == 1.0


def test_iou3d_symmetric_bounded_and_volume_ratio_for_nested_boxes():
    rng = np.random.default_rng(0)
    a, b = _random_boxes(rng, 30), _random_boxes(rng, 20)
    m = iou_3d(a, b)
    np.testing.assert_allclose(m, iou_3d(b, a).T)
    assert ((m >= 0) & (m <= 1)).all()
    outer = np.array([[0, 0, 0, 4, 4, 4.0]])
    inner = np.array([[1, 1, 1, 3, 3, 2.0]])
    assert np.isclose(iou_3d(outer, inner)[0, 0], (2 * 2 * 1) / 64)


def test_iou3d_of_flat_boxes_is_zero_not_nan():
    flat = np.array([[0, 0, 5, 2, 2, 5.0]])
    assert iou_3d(flat, flat)[0, 0] == 0.0


def test_iou3d_reduces_to_iou2d_with_a_shared_depth_slab():
    rng = np.random.default_rng(2)
    a, b = _random_boxes(rng, 10), _random_boxes(rng, 10)
    a[:, 2], a[:, 5] = 0, 1
    b[:, 2], b[:, 5] = 0, 1
    np.testing.assert_allclose(iou_3d(a, b), iou_2d(a[:, [0, 1, 3, 4]], b[:, [0, 1, 3, 4]]))


def test_depth_consistency_is_normalised_squared_difference():
    q = depth_consistency(np.array([10.0]), np.array([0.25]), np.array([11.0, 10.0]), np.array([0.75, 0.75]))
    np.testing.assert_allclose(q, [[1.0, 0.0]])


def test_dense_image_iou_is_bit_for_bit_the_pairwise_formula():
    """SORT's thresholds decide on exact values: the row-wise dense IoU must equal ``iou_2d_pairs`` exactly."""
    from tracker.costs import iou_2d_pairs, iou_2d_rows

    rng = np.random.default_rng(7)
    for _ in range(300):
        n, m = rng.integers(0, 12, 2)
        a, b = _random_boxes(rng, n)[:, [0, 1, 3, 4]], _random_boxes(rng, m)[:, [0, 1, 3, 4]]
        k = min(n, m) // 2
        b[:k] = a[:k] + rng.normal(0, 3, (k, 4))  # some pairs overlap closely
        got, want = iou_2d_rows(a.T, b.T), iou_2d_pairs(a[:, None, :], b[None, :, :])
        assert got.shape == want.shape and np.array_equal(got, want)
