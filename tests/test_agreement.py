"""The run summary, ``events`` and ``eval`` (TrackEval) count the same ID switches and fragmentations."""

from __future__ import annotations

import json
import re

import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app

runner = CliRunner()


def _three_counts(seq, tracker, tmp_path):
    rec, res = tmp_path / f"{tracker}.rrd", tmp_path / f"{seq.name}.txt"
    r = runner.invoke(app, ["run", str(seq), "-t", tracker, "-o", str(rec), "--results", str(res), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    row = re.search(rf"^\| {tracker} \| \d+ \| (\d+) \| (\d+) \|", r.output, re.M)
    summary = (int(row.group(1)), int(row.group(2)))
    kinds = [json.loads(line)["kind"] for line in runner.invoke(app, ["events", str(rec), "--json"]).output.splitlines() if line.startswith("{")]
    listed = (kinds.count("id_switch"), kinds.count("fragmentation"))
    scores = json.loads(runner.invoke(app, ["eval", str(seq), str(res), "--json"]).output)[seq.name][seq.name]
    return summary, listed, (int(scores["IDSW"]), int(scores["Frag"]))


@pytest.mark.parametrize("tracker", ["sort2d", "depth"])
def test_summary_events_and_eval_agree_on_pets09(tracker, tmp_path, shared):
    seq = shared("data", "MOT15", "train", "PETS09-S2L1")
    summary, listed, trackeval = _three_counts(seq, tracker, tmp_path)
    assert summary == listed == trackeval and trackeval[0] > 10


@pytest.mark.parametrize("scene", ["crossing", "long-occlusion", "crowd", "panning"])
def test_summary_events_and_eval_agree_on_the_synthetic_scenes(scene, tmp_path, scene_folder):
    seq = tmp_path / scene
    scene_folder(scene, seq)
    for tracker in ("sort2d", "depth"):
        summary, listed, trackeval = _three_counts(seq, tracker, tmp_path)
        assert summary == listed == trackeval, (tracker, summary, listed, trackeval)


def test_the_run_summary_scores_are_trackevals(tmp_path, scene_folder):
    """The table's HOTA / MOTA / IDF1 are TrackEval's on the run's own rows: the same as ``eval`` on the scene written out."""
    seq = tmp_path / "crossing"
    scene_folder("crossing", seq)
    res = tmp_path / "res.txt"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-o", str(tmp_path / "x.rrd"), "--results", str(res), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(next(line for line in r.output.splitlines() if line.startswith("{")))
    lane = summary["lanes"][0]
    scored = json.loads(runner.invoke(app, ["eval", str(seq), str(res), "--json"]).output)["res"][seq.name]
    for m in ("HOTA", "MOTA", "IDF1"):
        assert lane["scores"][m] == pytest.approx(scored[m], abs=1e-9), m
    assert lane["scores"]["IDSW"] == lane["id_switches"] and summary["completed"] is True
    assert 0 < lane["boxes"] <= lane["detections"] and lane["results"] == str(res)
    table = runner.invoke(app, ["run", "synthetic:crossing", "-o", str(tmp_path / "y.rrd")])
    row = re.search(r"^\| depth \| \d+ \| \d+ \| \d+ \| – \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|$", table.output, re.M)
    assert row is not None, table.output
    assert float(row.group(1)) == pytest.approx(scored["HOTA"], abs=0.006)


def test_a_run_that_reports_nothing_says_so(tmp_path):
    r = runner.invoke(app, ["run", "synthetic:crossing", "--set", "min_hits=1000", "-o", str(tmp_path / "x.rrd"), "--no-images"])
    assert r.exit_code == 0, r.output
    assert re.search(r"warning: depth reported no tracks from [\d,]+ detections", r.output), r.output
