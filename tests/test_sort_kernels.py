"""``sort2d``'s compiled kernels against their numpy references: equal to the last bit, NaN where they put NaN."""

import numpy as np
import pytest

from tracker import sort_assignment_kernels, sort_kernels as K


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
    boxes, finite = K.predicted_boxes(ours)
    np.testing.assert_array_equal(boxes, K.box_rows_reference(ref).T)
    np.testing.assert_array_equal(boxes, K.boxes_reference(ref, np.arange(n)))
    assert np.isnan(boxes[:, [2, 5]]).all()
    assert finite is K.boxes_finite_reference(boxes) is (n == 0)
    if n:
        assert np.isnan(boxes[-1]).all()  # s r < 0: no box
        _, finite = K.predicted_boxes(np.ascontiguousarray(ours[:, :-1]))  # without that column every box is finite
        assert finite is K.boxes_finite_reference(boxes[:-1]) is True


@pytest.mark.parametrize("n, m", [(0, 3), (3, 0), (1, 1), (9, 6), (30, 45)])
def test_iou_block_equals_the_reference_bit_for_bit(n, m):
    rng = np.random.default_rng(10 * n + m)

    def boxes(k):
        lo = rng.uniform(0, 300, (2, k))
        return np.vstack([lo, lo + rng.uniform(5, 120, (2, k))])

    t, d = boxes(n), boxes(m)
    d[:, : m // 2] = t[:, : m // 2] if n >= m // 2 else d[:, : m // 2]  # identical boxes: IoU exactly 1
    # as the step holds them: predicted descriptor boxes (N, 6) and detection descriptor rows (M, 7)
    track_rows = np.full((n, 6), np.nan)
    track_rows[:, [0, 1, 3, 4]] = t.T
    dets = np.column_stack([d[0], d[1], np.full(m, np.nan), d[2], d[3], np.full(m, np.nan), rng.uniform(0, 1, m)])
    ours = K.iou_boxes(track_rows, dets)
    np.testing.assert_array_equal(ours, K.iou_boxes_reference(track_rows, dets))
    np.testing.assert_array_equal(ours, K.iou_rows_reference(t, d))
    assert ours.shape == (n, m) and ((ours >= 0) & (ours <= 1)).all()
    if n and m // 2:
        assert (np.diag(ours[: m // 2, : m // 2]) == 1.0).all()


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
    # the whole of a match: the same update, with the counters and the last detections
    I = rng.integers(0, 9, (5, 20))
    D = rng.uniform(0, 1, (20, 7))
    both = [(T.copy(), I.copy(), D.copy()) for _ in range(2)]
    K.matched(*both[0], rows, z, cols, r, dets)
    K.matched_reference(*both[1], rows, z, cols, r, dets)
    for a, b in zip(*both):
        np.testing.assert_array_equal(a, b)
    Tm, Im, Dm = both[0]
    np.testing.assert_array_equal(Tm, ours)
    assert (Im[4, rows] == 0).all() and (Im[2:4, rows] == I[2:4, rows] + 1).all() and (Im[:, untouched] == I[:, untouched]).all()
    np.testing.assert_array_equal(Dm[rows], dets[cols])
    np.testing.assert_array_equal(Dm[untouched], D[untouched])


@pytest.mark.parametrize("n", [0, 1, 9])
def test_covariances_and_reported_boxes_equal_the_reference_bit_for_bit(n):
    rng = np.random.default_rng(20 + n)
    T = _columns(rng, n) if n else np.zeros((K.HEIGHT, 0))
    P = K.covariances(T)
    np.testing.assert_array_equal(P, K.covariances_reference(T))
    assert P.shape == (n, 7, 7)
    if n:  # the blocks where they belong: u's variance, u-du's covariance both ways, the ratio uncoupled
        assert (P[:, 0, 0] == T[8]).all() and (P[:, 0, 4] == T[12]).all() and (P[:, 4, 0] == T[12]).all()
        assert (P[:, 3, 3] == T[11]).all() and (P[:, 3, 4:] == 0).all() and np.array_equal(P, P.transpose(0, 2, 1))
    order = np.ascontiguousarray(rng.permutation(n)[: max(n - 2, 0)][::-1])  # some tracks, newest first
    boxes = K.boxes(T, order)
    np.testing.assert_array_equal(boxes, K.boxes_reference(T, order))
    np.testing.assert_array_equal(boxes, K.predicted_boxes(T)[0][order])


@pytest.mark.parametrize("seed", range(6))
def test_sort_assignment_equals_the_reference_on_both_of_its_paths(seed):
    """The shortcut (at most one pair above the threshold per row and column), the solver with pairs rejected
    below it, nothing above it at all, and empty sides: the same pairs and leftovers, in the same order."""
    from tracker.assignment import sort_assignment

    rng = np.random.default_rng(seed)
    n, m = rng.integers(1, 12, 2)
    cases = {
        "shortcut": np.where(rng.random((n, m)) < 0.15, 0.0, 0.0) + np.eye(n, m) * rng.uniform(0.4, 0.9),
        "solver": rng.uniform(0.0, 0.8, (n, m)) * (rng.random((n, m)) < 0.5),
        "nothing above": rng.uniform(0.0, 0.29, (n, m)),
        "rejected": np.array([[0.5, 0.4, 0.0], [0.45, 0.0, 0.0], [0.0, 0.0, 0.1]]),  # the solver pairs 2-2, then drops it
        "no tracks": np.zeros((0, m)),
        "no detections": np.zeros((n, 0)),
    }
    paths = set()
    for name, iou in cases.items():
        ours, ref = sort_assignment_kernels.sort_assignment(iou, 0.3), sort_assignment(iou, 0.3)
        for field in ("track_rows", "det_cols", "unmatched_tracks", "unmatched_dets"):
            np.testing.assert_array_equal(getattr(ours, field), getattr(ref, field), err_msg=f"{name}: {field}")
            assert getattr(ours, field).dtype == np.intp
        paths.add(name)
    assert len(paths) == 6
    rejected = sort_assignment_kernels.sort_assignment(cases["rejected"], 0.3)
    assert rejected.unmatched_tracks.tolist() == [2] and rejected.unmatched_dets.tolist() == [2]


@pytest.mark.parametrize("rule", [False, True])
def test_the_counters_and_the_report_equal_the_reference(rule):
    """Ages, lost streaks, reported rows newest first, first-time reports and expiries, flags set in place."""
    rng = np.random.default_rng(int(rule))
    n = 30
    I = np.vstack([np.arange(100, 100 + n), rng.integers(0, 50, n), rng.integers(0, 40, n),
                   rng.integers(0, 6, n), rng.integers(0, 3, n)]).astype(np.int64)
    B = rng.random((2, n)) < 0.5
    ours_I, ref_I, ours_B, ref_B = I.copy(), I.copy(), B.copy(), B.copy()
    K.age(ours_I)
    K.age_reference(ref_I)
    np.testing.assert_array_equal(ours_I, ref_I)
    for J, F in ((ours_I, ours_B), (ref_I, ref_B)):
        J[4, ::3], J[3, ::3] = 0, 4  # matched this frame, with a streak
        F[1, ::6] = False  # and some of them never reported before
    ours = K.report(ours_I, ours_B, rule, 3, 2)
    ref = K.report_reference(ref_I, ref_B, rule, 3, 2)
    for a, b in zip(ours, ref):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ours_B, ref_B)
    assert len(ours[0]) and len(ours[1]) and ours[2].any() and list(ours[0]) == sorted(ours[0], reverse=True)
