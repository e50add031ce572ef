"""``sort2d`` must output exactly what SORT's per-track filterpy loop outputs, row for row."""

import numpy as np
import pytest

from benchmarks.filterpy_sort import FilterpySort
from sort3d_viz.descriptors import build_descriptors
from sort3d_viz.motchallenge import MOTSequence
from sort3d_viz.synthetic import SyntheticSource
from tracker import make_tracker

from .conftest import shared_path
from .walkers import crossing_boxes


def _compare(frames_dets):
    ours, ref = make_tracker("sort2d"), FilterpySort()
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


def test_sort2d_equals_the_per_track_loop_on_a_synthetic_crowd():
    src = SyntheticSource("crowd", seed=1)
    assert _compare([f.detections for f in src.frames()]) > 500


@pytest.mark.parametrize("seq", ["PETS09-S2L1", "TUD-Campus", "ETH-Sunnyday", "KITTI-13"])
def test_sort2d_equals_the_per_track_loop_on_mot15(seq):
    folder = shared_path("data", "MOT15", "train", seq)
    src = MOTSequence(folder)
    dets = [f.detections for f in src.frames()]
    # The original SORT runs frames 1..last frame with a detection.
    last = max(k for k, d in enumerate(dets, 1) if len(d)) if any(len(d) for d in dets) else 0
    assert _compare(dets[:last]) > 100


def test_sort2d_equals_the_per_track_loop_with_hundreds_of_crossing_boxes():
    # Far above SPARSE_PAIRS: association runs on the overlapping pairs only and must still be SORT's.
    assert _compare(crossing_boxes(300, 40, seed=3)) > 8000
