"""Events against ground truth: counted as TrackEval counts them, explained from the tracker's record."""

import json

import numpy as np
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.events import EventDetector, avoided_switches
from sort3d_viz.pipeline import run_tracker
from sort3d_viz.recording import layout as L
from sort3d_viz.recording.readback import component_by_frame, component_rows, entity_paths, event_rows
from sort3d_viz.runner import plan
from sort3d_viz.sources.synthetic import SyntheticSource
from tracker import make_tracker

from .sinks import CallSink

runner = CliRunner()


def _events(tracker: str, scene: str = "crossing"):
    """Events of a tracker set up as ``sort3d-viz run`` sets it up (the scene's frame rate and depth)."""
    detector = EventDetector()
    sink = CallSink(detector.update)
    source = SyntheticSource(scene)
    p = plan(source, tracker, {})
    summary = run_tracker(source, p.tracker, [sink], p.depth)
    return detector.events, summary


def test_switches_are_the_clear_mot_switches_and_say_why():
    events, summary = _events("sort2d")
    switches = [e for e in events if e.kind == "id_switch"]
    assert len(switches) == summary.id_switches == 2
    hidden = next(e for e in switches if e.gt_id == 2)  # the person who walks behind person 1
    assert "occluded by gt 1" in hidden.cause
    assert "missed by the detector for" in hidden.cause
    assert f"old track #{hidden.old_track} was deleted" in hidden.cause and "(max_age)" in hidden.cause
    # The occlusion episode that caused it was logged, with its depth order.
    occ = [e for e in events if e.kind == "occlusion" and e.gt_id == 2 and e.other_gt == 1]
    assert occ and occ[0].frame < hidden.frame and "behind" in occ[0].cause


def test_every_recovery_follows_a_loss_of_the_same_track():
    events, _ = _events("depth", "crowd")
    recovered = [e for e in events if e.kind == "recovered"]
    assert recovered
    for r in recovered:
        losses = [e for e in events if e.kind == "lost" and e.gt_id == r.gt_id and e.track == r.track and e.frame < r.frame]
        assert losses, r.line()
        gap = r.frame - max(e.frame for e in losses)
        assert r.cause == (f"untracked for {gap} frames" if gap > 1 else "untracked for 1 frame")


def test_a_depth_gate_rejection_is_named_as_such():
    t = make_tracker("depth")
    det = lambda x, z: [x, 100, z - 0.2, x + 40, 200, z + 0.2, 0.9]  # noqa: E731
    for k in range(5):
        t.step(np.array([det(100 + 2 * k, 6.0)]))
    record = t.step(np.array([det(110, 14.0)]))  # same place in the image, 8 m further away
    why = EventDetector._assignment(record, old=1, new=2, det=0)
    assert "rejected by the gate" in why and "in metres d <= 10" in why


def test_avoided_switches_pair_up_trackers():
    sort_events, _ = _events("sort2d")
    depth_events, _ = _events("depth")
    marks = avoided_switches({"sort2d": sort_events, "depth": depth_events})
    sort_sw = [e for e in sort_events if e.kind == "id_switch"]
    depth_sw = [e for e in depth_events if e.kind == "id_switch"]
    assert len(depth_sw) < len(sort_sw)
    # A switch is marked exactly when the other tracker made none for that person within 10 frames.
    shared = lambda e, others: any(o.gt_id == e.gt_id and abs(o.frame - e.frame) <= 10 for o in others)  # noqa: E731
    assert [e for e, _ in marks["sort2d"]] == [e for e in sort_sw if not shared(e, depth_sw)]
    assert marks["sort2d"] and all(others == ["depth"] for _, others in marks["sort2d"])
    assert [e for e, _ in marks["depth"]] == [e for e in depth_sw if not shared(e, sort_sw)]


def test_events_command_lists_and_filters(tmp_path):
    out = tmp_path / "c.rrd"
    assert runner.invoke(app, ["run", "-t", "sort2d", "-o", str(out), "--no-images", "--no-depth"]).exit_code == 0
    r = runner.invoke(app, ["events", str(out), "--kind", "id_switch"])
    assert r.exit_code == 0
    lines = [line for line in r.output.splitlines() if "id switch" in line]
    assert len(lines) == 2 and all("occluded by" in line for line in lines)
    logged = [t for _, texts in component_rows(out, L.EVENTS, "TextLog:text") for t in texts if "id switch" in t]
    assert [line.split("] ", 1)[1] for line in lines] == logged  # one formatting: the recording's WARN lines
    r = runner.invoke(app, ["events", str(out), "--gt", "2", "--frames", "60:70", "--json"])
    rows = [json.loads(line) for line in r.output.splitlines() if line.startswith("{")]
    assert rows and all(row["gt_id"] == 2 and 60 <= row["frame"] <= 70 for row in rows)
    assert runner.invoke(app, ["events", str(out), "--kind", "nonsense"]).exit_code == 2
    r = runner.invoke(app, ["events", str(out), "--tracker", "foo"])
    assert r.exit_code == 2 and f"--tracker 'foo': {out} holds sort2d" in r.output


def test_events_says_when_the_run_had_no_ground_truth(tmp_path, scene_folder):
    from sort3d_viz.sources.synthetic import SyntheticSource

    seq = tmp_path / "no-truth"
    scene_folder("crossing", seq)
    (seq / "gt" / "gt.txt").unlink()
    out = tmp_path / "n.rrd"
    assert runner.invoke(app, ["run", str(seq), "-t", "sort2d", "-o", str(out), "--no-images", "--no-depth"]).exit_code == 0
    r = runner.invoke(app, ["events", str(out)])
    assert r.exit_code == 2 and "had no ground truth" in r.output and len(r.output.strip().splitlines()) == 1


def test_comparison_recording_keeps_trackers_apart_and_marks_avoided_switches(tmp_path):
    out = tmp_path / "cmp.rrd"
    r = runner.invoke(app, ["run", "-t", "sort2d,depth", "-o", str(out), "--no-depth"])
    assert r.exit_code == 0, r.output
    assert "| sort2d | 6 | 2 |" in r.output and "| depth |" in r.output
    paths = entity_paths(out)
    assert {"/world/camera/image/lanes/sort2d/tracks", "/world/camera/image/lanes/depth/tracks", "/world/camera/image/rgb", "/summary"} <= paths
    assert not any(p.endswith("/rgb") and p != "/world/camera/image/rgb" for p in paths)  # frames stored once
    rows = event_rows(out)
    assert {r["tracker"] for r in rows} == {"sort2d", "depth"}
    avoided = [r for r in rows if r["kind"] == "switch_avoided_by_other"]
    expected = avoided_switches({"sort2d": _events("sort2d")[0], "depth": _events("depth")[0]})
    assert len(avoided) == len(expected["sort2d"]) + len(expected["depth"]) >= 1
    assert all(r["tracker"] == "sort2d" and "depth" in r["cause"] for r in avoided)
    counters = component_by_frame(out, f"sort2d/{L.EVENT_STATS}/id_switch", "Scalars:scalars")
    assert counters[90] == [2.0]


def test_markers_fade_and_go(tmp_path):
    out = tmp_path / "m.rrd"
    assert runner.invoke(app, ["run", "-t", "sort2d", "-o", str(out), "--no-images", "--no-depth"]).exit_code == 0
    colours = component_by_frame(out, L.MARKERS_2D, "Points2D:colors")
    labels = component_by_frame(out, L.MARKERS_2D, "Points2D:labels")
    k = next(f for f, v in labels.items() if "id switch gt 3" in v)
    i = labels[k].index("id switch gt 3")
    alpha_now = colours[k][i] & 0xFF
    later = k + 5
    j = labels[later].index("id switch gt 3")
    assert (colours[later][j] & 0xFF) < alpha_now
    assert all("id switch gt 3" not in labels.get(f, []) for f in range(k + 15, 91))


def test_every_event_is_a_warn_line_with_its_frame(tmp_path):
    out = tmp_path / "w.rrd"
    assert runner.invoke(app, ["run", "-t", "sort2d", "-o", str(out), "--no-images", "--no-depth"]).exit_code == 0
    from sort3d_viz.recording.readback import component_rows

    texts = [(frame, t) for frame, value in component_rows(out, L.EVENTS, "TextLog:text") for t in value]
    levels = [lv for _, value in component_rows(out, L.EVENTS, "TextLog:level") for lv in value]
    assert len(texts) == len(levels) == len(event_rows(out)) > 0
    assert set(levels) == {"WARN"}
    assert all(text.startswith(f"frame {frame}:") for frame, text in texts)
