"""``run --interpolate``: gaps filled on the straight line (or smoothed), in the results and, apart, in the recording."""

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.interpolation import interpolate_rows, max_gap_frames, unreported_matches
from tracker import make_tracker
from sort3d_viz.recording import layout as L
from sort3d_viz.recording.readback import component_rows, entity_paths


def _row(frame, tid, x, y, w=10.0, h=20.0, score=0.9):
    return [frame, tid, x, y, w, h, score, -1, -1, -1]


def test_a_short_gap_is_filled_on_the_line_and_a_long_one_is_left():
    rows = np.array([_row(1, 1, 0, 0), _row(5, 1, 40, 8), _row(30, 1, 100, 8), _row(2, 2, 7, 7)])
    out, filled = interpolate_rows(rows, max_gap=5)
    track = out[out[:, 1] == 1]
    assert track[:, 0].tolist() == [1, 2, 3, 4, 5, 30]  # frames 6..29 are a gap of 24 > 5: left open
    np.testing.assert_allclose(track[1:4, 2], [10, 20, 30])
    np.testing.assert_allclose(track[1:4, 3], [2, 4, 6])
    assert filled.sum() == 3 and set(out[filled, 0].tolist()) == {2, 3, 4}
    assert (np.diff(out[:, 0]) >= 0).all()  # sorted by frame
    assert out[~filled].tolist() == sorted(rows.tolist(), key=lambda r: (r[0], r[1]))


def test_gaussian_smooths_a_jittery_track_without_moving_its_frames():
    rng = np.random.default_rng(1)
    frames = np.arange(1, 61)
    x = 3.0 * frames + rng.normal(0, 4, len(frames))
    rows = np.array([_row(f, 7, xi, 50) for f, xi in zip(frames, x)])
    out, filled = interpolate_rows(rows, max_gap=5, kind="gaussian")
    assert not filled.any() and out[:, 0].tolist() == frames.tolist()
    rough = lambda v: np.abs(np.diff(v, 2)).mean()  # noqa: E731
    assert rough(out[:, 2]) < 0.3 * rough(x)
    assert abs(out[:, 2].mean() - x.mean()) < 1.0


def test_held_rows_of_reported_tracks_come_in_marked_filled_and_the_others_are_dropped():
    rows = np.array([_row(3, 1, 20, 0), _row(4, 1, 30, 0)])
    held = np.array([[1, 1, 0, 0, 10, 20, 0.8], [2, 1, 10, 0, 10, 20, 0.8], [2, 9, 500, 0, 10, 20, 0.8]])
    out, filled = interpolate_rows(rows, max_gap=5, held=held)
    assert out[:, :2].tolist() == [[1, 1], [2, 1], [3, 1], [4, 1]]  # track 9 was never reported: a false alarm
    assert filled.tolist() == [True, True, False, False]
    assert out[0, 2] == 0 and out[0, 6] == pytest.approx(0.8) and out[0, 7] == -1  # the detection's box and score


def test_a_track_gets_back_the_frames_it_waited_to_be_confirmed_in():
    """Online, a new track is reported from its third frame (min_hits); offline it gets its first two back,
    with the boxes of the detections it took."""
    t = make_tracker("depth", use_depth=False)
    reported, held, dets = [], [], []
    for k in range(1, 7):
        d = np.array([[100.0 + 5 * k, 100.0, np.nan, 140.0 + 5 * k, 200.0, np.nan, 0.9]])
        r = t.step(d, frame=k)
        b = r.output_boxes[:, [0, 1, 3, 4]]
        reported.append(np.column_stack([np.full(len(b), k), r.output_ids, b[:, :2], b[:, 2:] - b[:, :2], r.output_scores]))
        held.append(unreported_matches(r, d))
        dets.append(d)
    online = np.concatenate(reported)
    assert online[:, 0].tolist() == [3, 4, 5, 6]
    out, filled = interpolate_rows(online, max_gap=5, held=np.concatenate(held))
    assert out[:, 0].tolist() == [1, 2, 3, 4, 5, 6] and filled.tolist() == [True, True, False, False, False, False]
    np.testing.assert_allclose(out[0, 2:6], [105.0, 100.0, 40.0, 100.0])  # frame 1's detection, as x, y, w, h


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="interpolation"):
        interpolate_rows(np.array([_row(1, 1, 0, 0)]), 5, kind="cubic")  # type: ignore[arg-type]


def test_max_gap_follows_the_frame_rate():
    assert max_gap_frames(20.0) == 20 and max_gap_frames(7.0) == 7 and max_gap_frames(0.2) == 1


def test_run_interpolate_fills_results_and_draws_the_filled_boxes_apart(tmp_path):
    runner = CliRunner()
    plain, filled = tmp_path / "plain.txt", tmp_path / "filled.txt"
    rec = tmp_path / "filled.rrd"
    r1 = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "-o", str(tmp_path / "p.rrd"), "--results", str(plain)])
    r2 = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "-o", str(rec), "--results", str(filled), "--interpolate", "linear"])
    assert r1.exit_code == 0 and r2.exit_code == 0, r1.output + r2.output
    a = np.loadtxt(plain, delimiter=",", ndmin=2)
    b = np.loadtxt(filled, delimiter=",", ndmin=2)
    assert len(b) > len(a)  # SORT's tracks break on every missed frame: there are gaps to fill
    kept = {(int(f), int(i)) for f, i in a[:, :2]}
    assert kept <= {(int(f), int(i)) for f, i in b[:, :2]}
    extra = {(int(f), int(i)) for f, i in b[:, :2]} - kept
    drawn = {(f, int(c)) for f, ids in component_rows(rec, L.FILLED_2D, "Boxes2D:class_ids") for c in ids}
    assert "/" + L.FILLED_2D in entity_paths(rec)
    assert drawn == extra  # every filled row, and only those, is drawn as filled


def test_run_interpolate_refuses_an_unknown_kind():
    result = CliRunner().invoke(app, ["run", "synthetic:crossing", "--interpolate", "spline"])
    assert result.exit_code != 0 and "--interpolate" in result.output
