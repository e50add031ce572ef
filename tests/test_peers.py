"""Peer trackers (roboflow ``trackers``, the ``[peers]`` extra) as lanes, and our default against them on real data."""

import csv

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.sources.motchallenge import MOTSequence
from sort3d_viz.peers import PEERS, PeerTracker, available
from sort3d_viz.pipeline import run_tracker
from sort3d_viz.results_writer import ResultsWriter
from sort3d_viz.runner import plan
from sort3d_viz.sources.synthetic import SyntheticSource

from .sinks import CallSink

runner = CliRunner()
needs_peers = pytest.mark.skipif(not available(), reason="the [peers] extra (roboflow trackers) is not installed")


@needs_peers
@pytest.mark.parametrize("name", list(PEERS))
def test_a_peer_reports_confirmed_tracks_on_our_detections(name):
    src = SyntheticSource("crossing")
    p = plan(src, name, {})
    assert isinstance(p.tracker, PeerTracker)
    shown = []

    def check(frame, desc, record):
        # every reported box is one of this frame's detections, named by its row
        np.testing.assert_allclose(record.output_boxes[:, [0, 1, 3, 4]], desc[record.output_det_indices][:, [0, 1, 3, 4]])
        shown.extend(record.output_ids.tolist())

    summary = run_tracker(src, p.tracker, [CallSink(check)], p.depth)
    assert summary.frames == 90 and len(shown) > 100 and min(shown) >= 1


@needs_peers
@pytest.mark.parametrize("alias", ["bytetrack", "ocsort", "botsort"])
def test_a_peer_shows_where_it_predicted_each_confirmed_track(alias):
    src = SyntheticSource("long-occlusion")
    p = plan(src, alias, {})
    assert p.tracker.name == "rf-" + alias  # the names people know them by
    reported: set[int] = set()
    coasting = []

    def check(frame, desc, record):
        # predictions are of tracks the peer has confirmed (reported before), made before this frame's update
        assert set(record.predicted_ids.tolist()) <= reported | set(record.output_ids.tolist())
        assert np.isfinite(record.predicted_boxes[:, [0, 1, 3, 4]]).all()
        coasting.extend(set(record.predicted_ids.tolist()) - set(record.output_ids.tolist()))
        reported.update(record.output_ids.tolist())

    run_tracker(src, p.tracker, [CallSink(check)], p.depth)
    assert coasting  # someone walks behind the occluder: the peer predicts them without reporting them


@needs_peers
def test_bench_runs_the_peers_beside_ours(tmp_path):
    r = runner.invoke(app, ["bench", "synthetic:crossing", "--trackers", "depth", "--no-ablation", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    rows = [row for row in csv.DictReader(open(tmp_path / "bench.csv")) if row["sequence"] == "synthetic combined"]
    assert {row["tracker"] for row in rows} == {"depth", *PEERS}


def test_peers_take_no_settings_and_say_so():
    r = runner.invoke(app, ["run", "-t", "rf-bytetrack", "--set", "min_hits=2", "--no-images", "--no-depth"])
    assert r.exit_code == 2 and "own defaults" in r.output


def _hota(folder, tracker, tmp_path, depth="auto"):
    from sort3d_viz.evaluation import evaluate

    src = MOTSequence(folder)
    p = plan(src, tracker, {}, depth=depth)
    out = tmp_path / f"{tracker}-{depth}.txt"
    run_tracker(src, p.tracker, [ResultsWriter(out)], p.depth)
    return evaluate(folder.parent, {folder.name: src.info.length}, {"t": {folder.name: out}})["t"][folder.name]["HOTA"]


@needs_peers
def test_with_a_calibrated_camera_the_default_beats_its_2d_twin_and_bytetrack(tmp_path, shared):
    """MOT17-09 with YOLOX detections and UCMCTrack's camera: metres help, on the same detections."""
    folder = shared("data", "MOT17", "yolox", "MOT17-09")
    ours = _hota(folder, "depth", tmp_path)
    assert ours > _hota(folder, "depth", tmp_path, depth="none") + 1.0
    assert ours > _hota(folder, "rf-bytetrack", tmp_path)


@needs_peers
def test_a_peer_is_a_lane_of_a_comparison_recording(tmp_path):
    from sort3d_viz.recording.readback import component_by_frame, event_rows

    out = tmp_path / "cmp.rrd"
    r = runner.invoke(app, ["run", "-t", "depth,rf-bytetrack", "-o", str(out), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    assert "| rf-bytetrack |" in r.output
    tracks = component_by_frame(out, "world/camera/image/lanes/rf-bytetrack/tracks", "Boxes2D:class_ids")
    assert sum(len(v) for v in tracks.values()) > 100
    assert any(row["tracker"] == "rf-bytetrack" for row in event_rows(out))
