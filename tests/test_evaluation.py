"""Scores are TrackEval's: the official oracle, online ID-switch parity, and depth's gain on the scenes."""

import csv
import pytest

pytest.importorskip("trackeval", reason="evaluation tests need TrackEval (pip install -e '.[test]')")

from sort3d_viz.clear_mot import IdentityMatcher  # noqa: E402
from sort3d_viz.evaluation import evaluate, seq_length  # noqa: E402
from sort3d_viz.sources.motchallenge import MOTSequence
from sort3d_viz.pipeline import run_tracker
from sort3d_viz.results_writer import ResultsWriter  # noqa: E402
from tracker import make_tracker  # noqa: E402

from .sinks import CallSink

_CSV_KEYS = {"HOTA": "HOTA___AUC", "DetA": "DetA___AUC", "AssA": "AssA___AUC", "LocA": "LocA___AUC", "MOTA": "MOTA", "MOTP": "MOTP", "IDF1": "IDF1"}


def test_reproduces_the_official_trackeval_scores_of_a_third_party_tracker(shared):
    gt_root = shared("data", "MOT17", "train")
    tracker_dir = shared("data", "MOT17", "trackers", "MoTT")
    seqs = {p.name: seq_length(p) for p in sorted(gt_root.iterdir()) if p.is_dir()}
    scores = evaluate(gt_root, seqs, {"MoTT": {s: tracker_dir / "data" / f"{s}.txt" for s in seqs}})["MoTT"]
    with open(tracker_dir / "trackeval_pedestrian_detailed.csv") as fh:
        rows = {r["seq"]: r for r in csv.DictReader(fh)}
    assert set(seqs) <= set(rows)
    for seq, row in rows.items():
        for ours, theirs in _CSV_KEYS.items():
            assert abs(scores[seq][ours] - 100 * float(row[theirs])) < 1e-3, (seq, ours)
        for key in ("IDSW", "MT", "ML", "Frag"):
            assert scores[seq][key] == float(row[key]), (seq, key)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory, scene_folder):
    root = tmp_path_factory.mktemp("scenes")
    for name in ("crossing", "long-occlusion", "crowd"):
        scene_folder(name, root / name)
    return root


def _run_all(scenes, tmp, trackers):
    results, online = {}, {}
    for label, (name, overrides) in trackers.items():
        results[label] = {}
        for seq in ("crossing", "long-occlusion", "crowd"):
            out = tmp / label / f"{seq}.txt"
            matcher = IdentityMatcher()
            counter = CallSink(lambda frame, d, record, m=matcher: m.update(frame.index, frame.truth.ids, frame.truth.boxes, record.output_ids, record.output_boxes[:, [0, 1, 3, 4]]))
            run_tracker(MOTSequence(scenes / seq), make_tracker(name, **overrides), [ResultsWriter(out), counter])
            results[label][seq] = out
            online[(label, seq)] = len(matcher.switches)
    lengths = {s: seq_length(scenes / s) for s in ("crossing", "long-occlusion", "crowd")}
    return evaluate(scenes, lengths, results), online


def test_depth_beats_sort2d_on_the_synthetic_scenes_and_online_switches_match_trackeval(scenes, tmp_path):
    scores, online = _run_all(scenes, tmp_path, {"sort2d": ("sort2d", {}), "depth": ("depth", {})})
    for (label, seq), n in online.items():
        assert scores[label][seq]["IDSW"] == n, (label, seq)
    both = scores["depth"]["COMBINED_SEQ"], scores["sort2d"]["COMBINED_SEQ"]
    assert both[0]["IDSW"] < both[1]["IDSW"]
    assert both[0]["HOTA"] >= both[1]["HOTA"]
    for seq in ("crossing", "long-occlusion", "crowd"):
        assert scores["depth"][seq]["HOTA"] >= scores["sort2d"][seq]["HOTA"], seq
