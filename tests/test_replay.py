"""Any tracker's results file as a lane (``-t results:PATH``): its events count what TrackEval counts."""

from __future__ import annotations

import csv
import json
import re
import shutil

import numpy as np
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.peers import available as peers_available
from sort3d_viz.replay import ResultsLane
from sort3d_viz.sources.motchallenge import MOTSequence

runner = CliRunner()


def _table(output: str) -> dict[str, tuple[int, int]]:
    """``{lane: (ID switches, fragmentations)}`` from a run's summary table."""
    return {m.group(1): (int(m.group(2)), int(m.group(3))) for m in re.finditer(r"^\| (\S+) \| \d+ \| (\d+) \| (\d+) \|", output, re.M)}


def _listed(rec, lane: str) -> tuple[int, int]:
    out = runner.invoke(app, ["events", str(rec), "--json", "--tracker", lane]).output
    kinds = [json.loads(line)["kind"] for line in out.splitlines() if line.startswith("{")]
    return kinds.count("id_switch"), kinds.count("fragmentation")


def _trackeval(seq, results) -> tuple[int, int]:
    r = runner.invoke(app, ["eval", str(seq), str(results), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output)[results.stem if results.stem != seq.name else seq.name][seq.name]
    return int(s["IDSW"]), int(s["Frag"])


def test_results_lanes_of_a_peer_ours_and_a_third_party_count_what_trackeval_counts_on_mot17_09(shared, tmp_path):
    seq = shared("data", "MOT17", "train", "MOT17-09-FRCNN")
    third_party = shared("data", "MOT17", "trackers", "MoTT")
    ours = ["sort2d"] + (["rf-bytetrack"] if peers_available() else [])
    r = runner.invoke(app, ["run", str(seq), "-t", ",".join(ours), "-o", str(tmp_path / "a.rrd"), "--results", str(tmp_path / "res"), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    files = {t: tmp_path / "res" / f"{seq.name}-{t}.txt" for t in ours}
    lanes = ",".join(f"results:{p}" for p in files.values()) + f",results:{third_party},sort2d"
    rec = tmp_path / "lanes.rrd"
    r = runner.invoke(app, ["run", str(seq), "-t", lanes, "-o", str(rec), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    table = _table(r.output)
    for t, path in files.items():
        lane = path.stem
        assert table[lane] == _listed(rec, lane) == _trackeval(seq, path), t
    assert table[f"{seq.name}-sort2d"] == table["sort2d"]  # the file replayed counts what the tracker counted live
    # The third party's file, with float32 boxes and ids from 0, against its official TrackEval scores.
    with open(third_party / "trackeval_pedestrian_detailed.csv", newline="") as fh:
        official = next(row for row in csv.DictReader(fh) if row["seq"] == seq.name)
    assert table["MoTT"] == _listed(rec, "MoTT") == (int(float(official["IDSW"])), int(float(official["Frag"])))
    assert table["MoTT"][0] > 10


def test_a_results_lane_replays_the_file_and_says_which_detections_it_used(tmp_path, scene_folder):
    seq = tmp_path / "crossing"
    scene_folder("crossing", seq)
    res = tmp_path / "sort2d.txt"
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d", "-o", str(tmp_path / "a.rrd"), "--results", str(res), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    rec = tmp_path / "b.rrd"
    r = runner.invoke(app, ["run", str(seq), "-t", f"results:{res},sort2d", "-o", str(rec), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    table = _table(r.output)
    # The lane is named after the file, sort2d.txt: "sort2d-results", beside the tracker sort2d itself.
    assert table["sort2d"] == table["sort2d-results"] == _trackeval(seq, res)
    events = runner.invoke(app, ["events", str(rec), "--tracker", "sort2d-results", "--kind", "id_switch"]).output
    assert "began at frame" in events or "ended at frame" in events or "drifted off" in events

    # Frame by frame: the file's ids and boxes, on the detections the tracker used.
    source = MOTSequence(seq)
    lane = ResultsLane.open(f"results:{res}", source.info)
    rows = np.loadtxt(res, delimiter=",", ndmin=2)
    seen: set[int] = set()
    from tracker import make_tracker
    from sort3d_viz.descriptors import build_descriptors

    twin = make_tracker("sort2d")
    for frame in source.frames():
        desc = build_descriptors(frame.detections, None)
        rec_live, rec_file = twin.step(desc, frame=frame.index), lane.step(desc, frame=frame.index)
        mine = rows[rows[:, 0] == frame.index]
        assert rec_file.output_ids.tolist() == mine[:, 1].astype(int).tolist()
        np.testing.assert_allclose(rec_file.output_boxes[:, [0, 1]], mine[:, 2:4])
        assert set(rec_file.births.tolist()) == set(mine[:, 1].astype(int).tolist()) - seen
        seen |= set(rec_file.births.tolist())
        live = dict(zip(rec_live.output_ids.tolist(), rec_live.output_det_indices.tolist()))
        used = dict(zip(rec_file.output_ids.tolist(), rec_file.output_det_indices.tolist()))
        agree = sum(live.get(i) == d for i, d in used.items())
        assert agree >= len(used) - 1, (frame.index, live, used)  # a box moved off its detection by the filter may sit on none
        assert set(rec_file.unmatched_det_indices.tolist()) == set(range(len(desc))) - {d for d in used.values() if d >= 0}


def test_a_folder_of_results_and_bad_results_files_say_what_is_wrong(tmp_path, scene_folder):
    seq = tmp_path / "crossing"
    scene_folder("crossing", seq)
    folder = tmp_path / "mytracker" / "data"
    folder.mkdir(parents=True)
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d", "-o", str(tmp_path / "a.rrd"), "--results", str(folder / "crossing.txt"), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["run", str(seq), "-t", f"results:{tmp_path / 'mytracker'}", "-o", str(tmp_path / "b.rrd"), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    assert "| mytracker |" in r.output  # TrackEval's layout <tracker>/data/<seq>.txt, named after the tracker

    bad = tmp_path / "bad.txt"
    shutil.copy(folder / "crossing.txt", bad)
    with open(bad, "a") as fh:
        fh.write("7,x,1,2,3,4,1,-1,-1,-1\n")
    n = sum(1 for _ in open(bad))
    for spec, message in [
        (f"results:{bad}", f"{bad}:{n}: not a MOTChallenge row"),
        (f"results:{tmp_path / 'nothing.txt'}", "no such results file or folder"),
        (f"results:{tmp_path}", "holds no results of crossing"),
    ]:
        r = runner.invoke(app, ["run", str(seq), "-t", spec, "-o", str(tmp_path / "c.rrd"), "--no-images"])
        assert r.exit_code == 2, r.output
        assert message in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["run", str(seq), "-t", f"results:{bad}", "--set", "max_age=3", "-o", str(tmp_path / "c.rrd")])
    assert r.exit_code == 2 and "--set" in r.output
