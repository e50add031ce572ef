"""OC-SORT's heading term and Hybrid-SORT's height-modulated IoU: opt-in settings of the depth tracker."""

import numpy as np
import pytest

from tracker import make_tracker
from tracker import direction
from tracker.costs import height_iou


def _history(*centres):
    """A track's history (newest first, NaN where it has none) from its earlier centres."""
    h = np.full((1, 2 * direction.HISTORY), np.nan)
    for k, c in enumerate(centres):
        h[0, 2 * k:2 * k + 2] = c
    return h


def test_a_detection_ahead_of_the_heading_agrees_and_one_behind_disagrees():
    history = _history((20.0, 0.0), (10.0, 0.0), (0.0, 0.0))  # moving right along x
    last = np.array([[30.0, 0.0]])
    dets = np.array([[45.0, 0.0], [5.0, 0.0], [20.0, 40.0]])  # ahead, behind, off to the side
    agree = direction.consistency(history, last, dets)[0]
    assert agree[0] == pytest.approx(0.5, abs=1e-3)
    assert agree[1] == pytest.approx(-0.5, abs=1e-3)
    assert abs(agree[2]) < 0.5 and agree[0] > agree[2] > agree[1]


def test_a_track_with_one_observation_has_no_heading_and_a_short_way_counts_in_proportion():
    last = np.array([[30.0, 0.0]])
    dets = np.array([[45.0, 0.0]])
    assert direction.consistency(_history(), last, dets)[0, 0] == 0.0
    history = _history((26.0, 0.0), (24.0, 0.0), (22.0, 0.0))  # 8 px over the span
    full = direction.consistency(history, last, dets)[0, 0]
    assert direction.consistency(history, last, dets, sure_motion=np.array([16.0]))[0, 0] == pytest.approx(full / 2)


def test_the_history_keeps_the_last_observations_newest_first():
    h = _history((20.0, 1.0), (10.0, 2.0), (0.0, 3.0))
    out = direction.remembered(h, np.array([[30.0, 0.0]]))
    assert out[0].tolist() == [30.0, 0.0, 20.0, 1.0, 10.0, 2.0]


def test_height_iou_is_the_shared_vertical_extent_over_both():
    a = np.array([[0.0, 0.0, 10.0, 100.0]])
    b = np.array([[50.0, 0.0, 60.0, 100.0], [0.0, 50.0, 10.0, 150.0], [0.0, 200.0, 10.0, 300.0]])
    np.testing.assert_allclose(height_iou(a, b)[0], [1.0, 50.0 / 150.0, -100.0 / 300.0])


def _walker(x, y=100.0, w=40.0, h=100.0):
    return [x, y, np.nan, x + w, y + h, np.nan, 0.9]


def test_the_heading_lowers_the_cost_ahead_and_raises_it_behind_and_the_record_says_so():
    """A track walking right: with the term, the detection at its prediction costs half the weight times its
    score less than without, one back where it came from as much more; the stage's label names the term."""
    costs = {}
    for weight in (0.0, 0.5):
        probe, t = (make_tracker("depth", use_depth=False, direction_weight=weight, direction_sure_motion=0.0) for _ in range(2))
        for k in range(8):
            probe.step(np.array([_walker(100.0 + 10 * k)]))
            t.step(np.array([_walker(100.0 + 10 * k)]))
        ahead = probe.step(np.empty((0, 7))).predicted_boxes[0, 0]  # where the track is predicted next
        stage = t.step(np.array([_walker(ahead), _walker(120.0)])).stages[0]
        costs[weight] = stage.cost[0]
        assert ("heading" in stage.cost_label) == (weight > 0)
    change = costs[0.5] - costs[0.0]
    np.testing.assert_allclose(change, [-0.5 * 0.9 * 0.5, 0.5 * 0.9 * 0.5], atol=1e-3)


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_heading_equals_the_reference(seed):
    """Tracks with full, partial (gaps) and no history, with and without the sure-motion scale: the kernel
    gives the reference's numbers to 1e-9 (and exact zeros where there is no heading)."""
    rng = np.random.default_rng(seed)
    n, m = 25, 14
    history = rng.uniform(0, 1000, (n, 2 * direction.HISTORY))
    history[rng.random((n, direction.HISTORY)).repeat(2, axis=1) < 0.3] = np.nan
    history[:3] = np.nan  # new tracks
    last = rng.uniform(0, 1000, (n, 2))
    last[5] = history[5, :2] if np.isfinite(history[5, :2]).all() else last[5]
    dets = rng.uniform(0, 1000, (m, 2))
    for sure in (None, rng.uniform(0, 200, n)):
        ours = direction.consistency(history, last, dets, sure)
        ref = direction.consistency_reference(history, last, dets, sure)
        np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
        assert (ours[:3] == 0).all() and np.abs(ours).max() > 0.1
    assert direction.consistency(history[:0], last[:0], dets).shape == (0, m)
    assert direction.consistency(history, last, dets[:0]).shape == (n, 0)
