"""C-BIoU's buffered IoU as a stage of the depth tracker (on by default, for tracks moving fast for their
size): a person who jumped off their prediction is kept."""

import numpy as np

from tracker import make_tracker
from tracker.costs import buffered, iou_2d


def _walker(x, y=100.0, w=40.0, h=100.0):
    return [x, y, np.nan, x + w, y + h, np.nan, 0.9]


def test_a_buffer_grows_each_side_by_its_share_of_the_size_and_makes_near_boxes_overlap():
    a = np.array([[0.0, 0.0, 10.0, 20.0]])
    np.testing.assert_allclose(buffered(a, 0.5), [[-5.0, -10.0, 15.0, 30.0]])
    b = np.array([[12.0, 0.0, 22.0, 20.0]])  # 2 px to the right: no overlap at all
    assert iou_2d(a, b)[0, 0] == 0.0
    # grown to [-5, 15] and [7, 27] along x, the full height shared: 8 px of 20 + 20 - 8
    np.testing.assert_allclose(iou_2d(buffered(a, 0.5), buffered(b, 0.5))[0, 0], 8.0 / 32.0)


def _jump(**settings):
    """A walker tracked for 8 frames that then lands a box width to the side of where it was heading."""
    t = make_tracker("depth", use_depth=False, **settings)
    for k in range(8):
        t.step(np.array([_walker(100.0 + 10 * k)]))
    first = t.step(np.array([_walker(180.0)]))
    return first, t.step(np.array([_walker(180.0 + 10 + 40)]))  # predicted near 190; lands at 230 (IoU 0)


def test_without_the_stage_the_jump_is_missed_and_with_it_the_same_track_takes_it():
    before, plain = _jump(buffered_stage=0.0)
    assert "buffered" not in [s.name for s in plain.stages]
    assert len(plain.matched_track_ids) == 0  # no stage could take it: the track coasts
    before, record = _jump()  # the default: buffer 0.5 for tracks moving at least 0.03 of their height a frame
    names = [s.name for s in record.stages]
    assert "buffered" in names
    stage = record.stages[names.index("buffered")]
    assert "grown 0.5" in stage.cost_label
    assert "moving >= 0.03 of their height a frame" in stage.gate  # the debugger says why a slow track is left out
    assert record.matched_track_ids.tolist() == before.output_ids.tolist()
    assert record.matched_stage.tolist() == [names.index("buffered")]


def test_the_stage_only_takes_tracks_moving_fast_for_their_size():
    """The walker moves 10 px a frame at 100 px tall (0.1 of its height): a floor below that keeps the rescue,
    one above it leaves the track to coast."""
    before, fast_enough = _jump(buffered_stage=0.5, buffered_stage_motion=0.05)
    assert fast_enough.matched_track_ids.tolist() == before.output_ids.tolist()
    _, too_slow = _jump(buffered_stage=0.5, buffered_stage_motion=0.5)
    assert len(too_slow.matched_track_ids) == 0
