"""The compiled check every frame's descriptors pass through, against its numpy reference, and the errors it leads to."""

import numpy as np
import pytest

from tracker import input_check, make_tracker
from tracker.errors import TrackerInputError
from tracker.tracker import MAX_COORDINATE


def _frame(rng: np.random.Generator, m: int) -> np.ndarray:
    lo = rng.uniform(0, 1000, (m, 2))
    z = rng.uniform(1, 30, m)
    return np.column_stack([lo[:, 0], lo[:, 1], z, lo[:, 0] + rng.uniform(5, 90, m), lo[:, 1] + rng.uniform(5, 200, m), z + 0.5, rng.uniform(0, 1, m)])


#: one broken entry each: (row, column, value)
_FAULTS = [(1, 0, np.nan), (2, 4, np.inf), (0, 3, 5.0), (3, 1, 1000.0), (1, 3, 2e8), (2, 0, -2e8),
           (0, 2, np.nan), (3, 5, -np.inf), (1, 2, -40.0), (2, 5, 3e8), (0, 6, np.nan)]


@pytest.mark.parametrize("uses_depth", [False, True])
def test_the_kernel_gives_the_references_answer_for_good_frames_and_each_kind_of_broken_row(uses_depth):
    rng = np.random.default_rng(3)
    good = _frame(rng, 5)
    assert input_check.descriptors_fit(good, uses_depth, MAX_COORDINATE) is True
    assert input_check.descriptors_fit(good[:0], uses_depth, MAX_COORDINATE) is True
    answers = []
    for row, col, value in _FAULTS:
        bad = good.copy()
        bad[row, col] = value
        ours = input_check.descriptors_fit(bad, uses_depth, MAX_COORDINATE)
        assert ours is input_check.descriptors_fit_reference(bad, uses_depth, MAX_COORDINATE), (row, col, value)
        answers.append(ours)
    # the box faults fail either way; the depth faults only for a tracker that uses depth; the confidence never
    assert answers == [False] * 6 + [not uses_depth] * 4 + [True]
    # a view that is not C-contiguous takes the reference, with the same answer
    assert input_check.descriptors_fit(np.asfortranarray(good), uses_depth, MAX_COORDINATE) is True


@pytest.mark.parametrize("name", ["sort2d", "depth"])
def test_a_frame_the_check_refuses_is_named_with_its_row(name):
    """The fused SORT step (the kernel) and the shared loop (the reference) refuse the same frame the same way."""
    rng = np.random.default_rng(4)
    tracker = make_tracker(name)
    assert tracker.compiled_input_check is (name == "sort2d")
    dets = _frame(rng, 4)
    tracker.step(dets)
    dets[2, 4] = dets[2, 1]  # zero height
    with pytest.raises(TrackerInputError, match="frame 2: detection row 2 has zero width or height"):
        tracker.step(dets)
    assert tracker.frame_count == 1  # refused before anything changed
