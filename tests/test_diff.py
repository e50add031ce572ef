"""``sort3d-viz diff``: the switches and fragmentations between two runs account for the change in TrackEval's counts."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.diff import diff_events
from sort3d_viz.recording.readback import component_rows, recording_id

runner = CliRunner()


def _changes(*args: str) -> list[dict]:
    r = runner.invoke(app, ["diff", *args, "--json"])
    assert r.exit_code == 0, r.output
    return [json.loads(line) for line in r.output.splitlines() if line.startswith("{")]


def _trackeval(seq, results) -> tuple[int, int]:
    r = runner.invoke(app, ["eval", str(seq), str(results), "--json"])
    assert r.exit_code == 0, r.output
    s = next(iter(json.loads(r.output).values()))[seq.name]
    return int(s["IDSW"]), int(s["Frag"])


def _accounting(changes: list[dict], kind: str) -> int:
    return sum(1 for c in changes if c["kind"] == kind and c["change"] == "appeared") - sum(1 for c in changes if c["kind"] == kind and c["change"] == "disappeared")


def test_diff_of_one_setting_accounts_for_trackevals_change_on_eth_sunnyday(shared, tmp_path):
    # (354 frames: PETS09-S2L1's 795 made this the suite's slowest test)
    seq = shared("data", "MOT15", "train", "ETH-Sunnyday")
    runs = {}
    for name, extra in (("a", []), ("b", ["--set", "max_age=5"])):
        r = runner.invoke(app, ["run", str(seq), *extra, "-o", str(tmp_path / f"{name}.rrd"), "--results", str(tmp_path / f"{name}.txt"), "--no-images", "--no-depth"])
        assert r.exit_code == 0, r.output
        runs[name] = _trackeval(seq, tmp_path / f"{name}.txt")
    changes = _changes(str(tmp_path / "a.rrd"), str(tmp_path / "b.rrd"))
    assert _accounting(changes, "id_switch") == runs["b"][0] - runs["a"][0]
    assert _accounting(changes, "fragmentation") == runs["b"][1] - runs["a"][1]
    assert sum(c["kind"] == "id_switch" for c in changes) > 5  # a setting that changes something
    # Each change comes with the run's own cause and what the other run did with that person.
    assert all(c["event"]["cause"] for c in changes if c["kind"] == "id_switch")

    # The layer over B: B's recording id, one log row per change at its frame.
    r = runner.invoke(app, ["diff", str(tmp_path / "a.rrd"), str(tmp_path / "b.rrd"), "-o", str(tmp_path / "d.rrd")])
    assert r.exit_code == 0, r.output
    assert recording_id(tmp_path / "d.rrd") == recording_id(tmp_path / "b.rrd")
    rows = component_rows(tmp_path / "d.rrd", "events/diff", "TextLog:text")
    assert sorted(f for f, _ in rows) == sorted(c["frame"] for c in changes)
    assert "B - A" in r.output and "only in A" in r.output


def test_diff_compares_two_lanes_of_one_recording_and_refuses_what_it_cannot(tmp_path, scene_folder):
    seq = tmp_path / "crossing"
    scene_folder("crossing", seq)
    rec = tmp_path / "both.rrd"
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d,depth", "-o", str(rec), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    counts = {}
    for line in r.output.splitlines():
        parts = [p.strip() for p in line.split("|")]
        if len(parts) > 4 and parts[1] in ("sort2d", "depth"):
            counts[parts[1]] = (int(parts[3]), int(parts[4]))
    changes = _changes(str(rec), "--lane-a", "sort2d", "--lane-b", "depth")
    assert _accounting(changes, "id_switch") == counts["depth"][0] - counts["sort2d"][0]
    assert _accounting(changes, "fragmentation") == counts["depth"][1] - counts["sort2d"][1]
    for args, message in [
        ([str(rec)], "holds several lanes"),
        ([str(rec), "--lane-a", "sort2d", "--lane-b", "sort2d"], "with itself"),
        ([str(rec), "--lane-a", "foo"], "--lane-a 'foo'"),
        ([str(tmp_path / "none.rrd")], "no such recording"),
    ]:
        r = runner.invoke(app, ["diff", *args])
        assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output, (args, r.output)


def test_diff_of_runs_of_two_scenes_is_refused_in_one_line(tmp_path):
    """Every event of another scene would read as a change: the lanes' run facts name their sequence."""
    recs = []
    for name in ("crossing", "crowd"):
        rec = tmp_path / f"{name}.rrd"
        r = runner.invoke(app, ["run", f"synthetic:{name}", "-t", "sort2d", "-o", str(rec), "--no-images", "--no-depth"])
        assert r.exit_code == 0, r.output
        recs.append(rec)
    r = runner.invoke(app, ["diff", *map(str, recs)])
    assert r.exit_code == 2 and "is a run of synthetic-crossing" in r.output and "of synthetic-crowd" in r.output, r.output
    assert "a diff compares two runs of one sequence" in r.output and "Traceback" not in r.output


def test_matching_is_one_to_one_by_kind_person_and_frame():
    def ev(kind, gt, frame):
        return {"kind": kind, "gt_id": gt, "frame": frame, "track": 1, "old_track": 2, "other_gt": -1, "cause": "c"}

    a = [ev("id_switch", 1, 10), ev("id_switch", 2, 20), ev("fragmentation", 1, 10), ev("lost", 3, 5)]
    b = [ev("id_switch", 1, 10), ev("id_switch", 2, 21), ev("id_switch", 4, 30), ev("lost", 2, 19)]
    d = diff_events(a, b, window=3)
    assert d.unchanged == {"id_switch": 1, "fragmentation": 0}
    assert [(c.change, c.gt_id, c.frame) for c in d.of("appeared", "id_switch")] == [("appeared", 2, 21), ("appeared", 4, 30)]
    assert [(c.gt_id, c.frame) for c in d.of("disappeared", "id_switch")] == [(2, 20)]
    assert [(c.gt_id, c.frame) for c in d.of("disappeared", "fragmentation")] == [(1, 10)]
    moved = d.of("disappeared", "id_switch")[0]
    assert [o["frame"] for o in moved.other] == [19, 21]  # what B did with gt 2 instead: lost at 19, switched at 21
    assert len(d.of("appeared", "id_switch")) - len(d.of("disappeared", "id_switch")) == d.counts_b["id_switch"] - d.counts_a["id_switch"]
