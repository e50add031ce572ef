"""Issue 24's dead ends: each mistake gets one line naming what is wrong, and nothing half-written is left."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from tracker import TRACKERS, make_config

runner = CliRunner()


def _one_line_error(r, *needles: str) -> None:
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and all(n in r.output for n in needles), r.output


def test_every_trackers_defaults_pass_their_own_ranges():
    for name in TRACKERS:
        make_config(name)


@pytest.mark.parametrize("setting, says", [
    ("iou_threshold=7", "must lie in [0, 1]"), ("metric_gate=0", "must be above 0"),
    ("max_age_seconds=-1", "must not be negative"), ("metric_weight=1.5", "must lie in [0, 1]"),
])
def test_settings_out_of_range_are_refused(setting, says, tmp_path):
    r = runner.invoke(app, ["run", "synthetic:crossing", "--set", setting, "-o", str(tmp_path / "x.rrd")])
    _one_line_error(r, f"setting {setting.split('=')[0]}=", says)
    assert not (tmp_path / "x.rrd").exists()


def test_a_min_score_above_every_detection_is_not_a_perfect_empty_run(tmp_path):
    r = runner.invoke(app, ["run", "synthetic:crossing", "--min-score", "5", "-o", str(tmp_path / "x.rrd"), "--no-images"])
    assert r.exit_code == 0 and "but not one detection to track" in r.output, r.output


def test_detection_rows_past_seq_length_are_named(tmp_path, scene_folder):
    seq = tmp_path / "seq"
    scene_folder("crossing", seq)
    det = seq / "det" / "det.txt"
    det.write_text(det.read_text() + "95,-1,10,10,20,40,0.9,-1,-1,-1\n")
    r = runner.invoke(app, ["run", str(seq), "-o", str(tmp_path / "x.rrd"), "--no-images"])
    assert r.exit_code == 0 and f"note: {det}: 1 rows lie outside frames 1..90" in r.output, r.output


def test_eval_given_gt_txt_names_the_folder(tmp_path, scene_folder):
    seq = tmp_path / "seq"
    scene_folder("crossing", seq)
    r = runner.invoke(app, ["eval", str(seq / "gt" / "gt.txt"), str(seq / "det" / "det.txt")])
    _one_line_error(r, "give the ground truth's folder, not a file", f"the sequence folder is {seq}")


def test_eval_of_boxes_that_never_meet_the_truth_warns(tmp_path, scene_folder):
    seq = tmp_path / "seq"
    scene_folder("crossing", seq)
    rows = np.loadtxt(seq / "gt" / "gt.txt", delimiter=",", ndmin=2)
    rows[:, 2] += 5000  # another sequence's people: the frames fit, the boxes are elsewhere
    res = tmp_path / "other.txt"
    np.savetxt(res, rows[:, :7], delimiter=",", fmt="%g")
    r = runner.invoke(app, ["eval", str(seq), str(res)])
    assert r.exit_code == 0 and "its boxes hardly meet the ground truth" in r.output, r.output


def test_a_results_lane_of_another_sequence_warns(tmp_path, scene_folder):
    """``-t results:`` with a file whose frames fit but whose boxes sit on none of this sequence's detections."""
    seq = tmp_path / "seq"
    scene_folder("crossing", seq)
    rows = np.loadtxt(seq / "gt" / "gt.txt", delimiter=",", ndmin=2)
    rows[:, 2] += 5000  # another sequence's people
    other = tmp_path / "other.txt"
    np.savetxt(other, np.column_stack([rows[:, :6], np.ones(len(rows)), -np.ones((len(rows), 3))]), delimiter=",", fmt="%g")
    r = runner.invoke(app, ["run", str(seq), "-t", f"results:{other}", "-o", str(tmp_path / "x.rrd"), "--no-images"])
    assert r.exit_code == 0 and "of its" in r.output and "boxes sit on this sequence's detections; are these results of this sequence?" in r.output, r.output
    own = tmp_path / "own.txt"  # the sequence's own truth as results sits on its detections: no warning
    np.savetxt(own, np.column_stack([np.loadtxt(seq / "gt" / "gt.txt", delimiter=",", ndmin=2)[:, :6], np.ones(len(rows)), -np.ones((len(rows), 3))]),
               delimiter=",", fmt="%g")
    r = runner.invoke(app, ["run", str(seq), "-t", f"results:{own}", "-o", str(tmp_path / "y.rrd"), "--no-images"])
    assert r.exit_code == 0 and "are these results of this sequence" not in r.output, r.output


def test_bench_on_a_video_is_one_line_and_leaves_no_empty_table(tmp_path):
    video = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (160, 120))
    for i in range(5):
        w.write(np.full((120, 160, 3), 40 * i, np.uint8))
    w.release()
    out = tmp_path / "bench"
    r = runner.invoke(app, ["bench", str(video), "-o", str(out), "--no-peers"])
    _one_line_error(r, "scoring needs ground truth")
    assert not (out / "bench.md").exists()


def test_an_empty_depth_model_path(tmp_path):
    _one_line_error(runner.invoke(app, ["run", "synthetic:crossing", "--depth", "model:", "-o", str(tmp_path / "x.rrd")]),
                    "--depth model: needs the model's file")


def test_view_without_a_display_points_at_web(tmp_path, monkeypatch):
    rec = tmp_path / "x.rrd"
    assert runner.invoke(app, ["run", "-t", "sort2d", "-o", str(rec), "--no-images"]).exit_code == 0
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    _one_line_error(runner.invoke(app, ["view", str(rec)]), "no display to open the viewer on: add --web")


def test_view_web_on_a_busy_port_is_one_line(tmp_path):
    import socket

    rec = tmp_path / "x.rrd"
    assert runner.invoke(app, ["run", "-t", "sort2d", "-o", str(rec), "--no-images"]).exit_code == 0
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        _one_line_error(runner.invoke(app, ["view", str(rec), "--web", "--port", str(port)]), f"--port {port}: something already listens there")


def test_trackers_lists_the_peers_and_results_lanes_too():
    out = runner.invoke(app, ["trackers"]).output
    assert "rf-bytetrack (or bytetrack)" in out and "results:PATH" in out
    assert "euclid3d: the seed's centroid / Euclidean variant; as the seed wrote it" in out


def test_a_fifo_as_det_txt_is_refused_not_waited_on(tmp_path, scene_folder):
    import os

    seq = tmp_path / "seq"
    scene_folder("crossing", seq)
    det = seq / "det" / "det.txt"
    det.unlink()
    os.mkfifo(det)
    _one_line_error(runner.invoke(app, ["run", str(seq), "-o", str(tmp_path / "x.rrd")]), f"{det}: not a regular file")


def test_a_huge_sparse_det_txt_is_refused_by_its_size(tmp_path, scene_folder):
    seq = tmp_path / "seq"
    scene_folder("crossing", seq)
    with open(seq / "det" / "det.txt", "r+b") as f:
        f.truncate(3 << 30)  # sparse: 3 GiB on paper, nothing on disk
    _one_line_error(runner.invoke(app, ["run", str(seq), "-o", str(tmp_path / "x.rrd")]), "text files of at most 1 GiB are read")


@pytest.mark.parametrize("values, says", [("[]", "sweeps nothing"), ("[" + ",".join(str(i) for i in range(1, 201)) + "]", "a grid holds at most 10,000")])
def test_grids_that_sweep_nothing_or_too_much(tmp_path, values, says):
    grid = tmp_path / "g.toml"
    grid.write_text(f'sources = ["synthetic:crossing"]\n[[trackers]]\nname = "sort2d"\nmax_age = {values}\nmin_hits = {values}\n')
    _one_line_error(runner.invoke(app, ["sweep", str(grid), "-o", str(tmp_path / "s")]), says)


def test_a_sweep_counts_its_runs_as_they_finish(tmp_path):
    grid = tmp_path / "g.toml"
    grid.write_text('sources = ["synthetic:crossing"]\n[[trackers]]\nname = "sort2d"\nmax_age = [1, 5]\n')
    r = runner.invoke(app, ["sweep", str(grid), "-o", str(tmp_path / "s")])
    assert r.exit_code == 0 and "[1/2, about" in r.output and "[2/2, about 0 s left]" in r.output, r.output
