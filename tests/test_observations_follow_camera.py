"""``observations_follow_camera``: a track's last detection and remembered heading move with the image motion, as
Deep OC-SORT moves its observations, so that a recovery by the box last seen and a heading are in this frame's pixels."""

import numpy as np
import pytest

from tracker import direction
from tracker.depth import DepthConfig, DepthModel
from tracker.tracker import Tracker
from tracker.view import View


def _walked(follow: bool) -> Tracker:
    """A tracker that has seen one person walk right for four frames."""
    tracker = Tracker(DepthModel(DepthConfig(frame_rate=10.0, observations_follow_camera=follow)), "depth")
    for k in range(4):
        u = 400.0 + 10 * k
        tracker.step(np.array([[u - 20, 300.0, 5.8, u + 20, 420.0, 6.2, 0.9]]))
    return tracker


@pytest.mark.parametrize("follow", [True, False])
def test_the_last_detection_and_the_heading_move_with_the_image_motion_only_when_asked(follow):
    tracker = _walked(follow)
    model = tracker.model
    history = slice(len(model.memory_names) - len(direction.NAMES), len(model.memory_names))
    before_dets, before_memory = tracker.last_dets.copy(), tracker.memory[:, history].copy()
    A = np.array([[1.1, 0.0, 30.0], [0.0, 1.1, -10.0]])  # a zoom and a pan
    tracker.step(np.empty((0, 7)), view=View(image_motion=A))  # the person is missed: only the camera moved
    dets, memory = tracker.last_dets, tracker.memory[:, history]
    moved = lambda p: p @ A[:, :2].T + A[:, 2]  # noqa: E731
    if follow:
        np.testing.assert_allclose(dets[:, [0, 1]], moved(before_dets[:, [0, 1]]))
        np.testing.assert_allclose(dets[:, [3, 4]], moved(before_dets[:, [3, 4]]))
        known = np.isfinite(before_memory)
        assert known.any()
        np.testing.assert_allclose(memory.reshape(-1, 2), moved(before_memory.reshape(-1, 2)))
    else:
        np.testing.assert_array_equal(dets, before_dets)
        np.testing.assert_array_equal(memory, before_memory)
    np.testing.assert_array_equal(dets[:, [2, 5, 6]], before_dets[:, [2, 5, 6]])  # depths and score stay
