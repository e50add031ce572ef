"""The eval and bench commands: TrackEval's numbers on the command line, tables and chart."""

import csv
import json

from typer.testing import CliRunner

from sort3d_viz.cli import app

runner = CliRunner()


def test_eval_prints_the_official_scores_as_json_and_csv(shared):
    gt = shared("data", "MOT17", "train")
    res = shared("data", "MOT17", "trackers", "MoTT", "data")
    r = runner.invoke(app, ["eval", str(gt), str(res), "--json"])
    assert r.exit_code == 0, r.output
    scores = json.loads(r.output)["MoTT"]
    assert round(scores["MOT17-02-FRCNN"]["HOTA"], 3) == 52.538 and scores["MOT17-02-FRCNN"]["IDSW"] == 168
    r = runner.invoke(app, ["eval", str(gt), str(res), "--csv"])
    rows = list(csv.DictReader(r.output.splitlines()))
    assert {row["sequence"] for row in rows} >= {"MOT17-04-FRCNN", "COMBINED_SEQ"}


def test_kitti_ground_truth_scored_as_results_is_perfect_in_2d_and_3d(tmp_path, shared):
    root = shared("data", "KITTI", "tracking", "training")
    res = tmp_path / "labels"
    res.mkdir()
    (res / "0001.txt").write_text((root / "label_02" / "0001.txt").read_text())
    r = runner.invoke(app, ["eval", str(root), str(res), "--kitti-3d", "--json"])
    assert r.exit_code == 0, r.output
    scores = json.loads(r.output)
    for name in ("labels (2D)", "labels (3D)"):
        m = scores[name]["0001"]
        assert m["HOTA"] > 99.9 and m["IDSW"] == 0, (name, m)


def test_bench_writes_a_table_with_the_depth_ablation_and_a_chart(tmp_path):
    r = runner.invoke(app, ["bench", "synthetic:crossing", "--trackers", "sort2d,depth", "--no-peers", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    rows = [row for row in csv.DictReader(open(tmp_path / "bench.csv")) if not row["sequence"].endswith("combined")]
    assert {row["tracker"] for row in rows} == {"sort2d", "depth", "depth/none"}
    by = {row["tracker"]: row for row in rows}
    assert float(by["depth"]["IDSW"]) < float(by["sort2d"]["IDSW"])
    md = (tmp_path / "bench.md").read_text()
    assert "depth/none" in md and "synthetic combined" in md
    assert (tmp_path / "radar.png").stat().st_size > 5000


def test_bench_keeps_same_named_sequences_of_two_groups_apart(tmp_path, shared):
    """MOT17/yolox/MOT17-09 and MOT17/valhalf/MOT17-09 share a name: each keeps its own results and scores
    (they used to write one results file, and the group scored last took the other's)."""
    yolox, valhalf = shared("data", "MOT17", "yolox", "MOT17-09"), shared("data", "MOT17", "valhalf", "MOT17-09")
    r = runner.invoke(app, ["bench", str(yolox), str(valhalf), "--trackers", "sort2d", "--no-peers", "--no-ablation", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    rows = {row["sequence"]: row for row in csv.DictReader(open(tmp_path / "bench.csv"))}
    assert {"MOT17_yolox/MOT17-09", "MOT17_valhalf/MOT17-09"} <= set(rows), sorted(rows)
    a, b = rows["MOT17_yolox/MOT17-09"], rows["MOT17_valhalf/MOT17-09"]
    assert a["group"] == "MOT17 yolox" and b["group"] == "MOT17 valhalf"
    assert int(a["frames"]) == 525 and int(b["frames"]) < int(a["frames"])  # val-half is the second half
    assert a["HOTA"] != b["HOTA"]
    yolox_file = tmp_path / "results" / "sort2d" / "MOT17_yolox" / "MOT17-09.txt"
    valhalf_file = tmp_path / "results" / "sort2d" / "MOT17_valhalf" / "MOT17-09.txt"
    assert yolox_file.read_text() != valhalf_file.read_text()


def test_radar_axes_run_from_0_to_100_outward_better():
    from sort3d_viz.bench import radar_values

    worst = radar_values({"HOTA": 40.0, "MOTA": -12.0, "IDF1": 50.0, "IDSW": 80.0}, most_switches=80.0)
    best = radar_values({"HOTA": 60.0, "MOTA": 70.0, "IDF1": 75.0, "IDSW": 0.0}, most_switches=80.0)
    assert worst == [40.0, 0.0, 50.0, 0.0] and best == [60.0, 70.0, 75.0, 100.0]
    assert radar_values({"HOTA": 1.0, "MOTA": 1.0, "IDF1": 1.0, "IDSW": 0.0}, most_switches=0.0)[3] == 100.0


def test_eval_refuses_missing_inputs(tmp_path):
    r = runner.invoke(app, ["eval", str(tmp_path / "nope"), str(tmp_path)])
    assert r.exit_code == 2 and "no such ground-truth folder" in r.output


def test_eval_names_the_users_file_and_line_of_a_bad_row(tmp_path, scene_folder):
    scene_folder("crossing", tmp_path / "gt" / "crossing")
    good = "1,1,10,10,20,40,0.9,-1,-1,-1\n2,1,11,10,20,40,0.9,-1,-1,-1\n"
    cases = {
        "garbage": (b"\x00\x01PNG\x89 not text at all", "not a readable text file"),
        "words": (good + "three,1,10,10,20,40,1,-1,-1,-1\n", ":3: not a MOTChallenge row"),
        "short": (good + "3,1,10,10\n", ":3: not a MOTChallenge row"),
        "late": (good + "500,1,10,10,20,40,1,-1,-1,-1\n", ":3: frame 500 is outside the sequence (1..90)"),
        "twice": (good + "2,1,12,10,20,40,1,-1,-1,-1\n", ":3: id 1 appears twice in frame 2"),
        "nan": ("1,1,nan,10,20,40,1,-1,-1,-1\n", ":1: not a MOTChallenge row"),
    }
    for name, (content, needle) in cases.items():
        f = tmp_path / f"{name}.txt"
        f.write_bytes(content if isinstance(content, bytes) else content.encode())
        r = runner.invoke(app, ["eval", str(tmp_path / "gt" / "crossing"), str(f)])
        assert r.exit_code == 2, (name, r.output)
        assert r.output.startswith(f"error: {f}") and needle in r.output, (name, r.output)
        assert len(r.output.strip().splitlines()) == 1 and "Traceback" not in r.output
