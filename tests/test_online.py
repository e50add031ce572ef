"""``OnlineTracker``: plain boxes from the caller's loop give, frame by frame, what ``sort3d-viz run`` gives."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz import OnlineTracker
from sort3d_viz.cli import app
from sort3d_viz.recording.readback import component_by_frame, entity_paths
from sort3d_viz.sources import open_sources
from sort3d_viz.sources.motchallenge import read_rows
from sort3d_viz.sources.results import result_rows

ROOT = Path(__file__).resolve().parents[1]


def _det_frames(seq: Path, length: int) -> list[np.ndarray]:
    """The sequence's det.txt as a detector would hand it over: (N, 5) ``[x1, y1, x2, y2, score]`` per frame."""
    d = read_rows(seq / "det" / "det.txt", 7)
    out = []
    for k in range(1, length + 1):
        r = d[d[:, 0] == k]
        out.append(np.column_stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5], r[:, 6]]))
    return out


@pytest.mark.parametrize("parts", [("MOT17", "train", "MOT17-09-FRCNN"), ("MOT17", "yolox", "MOT17-09"), ("DanceTrack", "val", "dancetrack0073")],
                         ids=["mot17-frcnn", "mot17-yolox-calibrated", "dancetrack"])
def test_online_rows_equal_runs_frame_by_frame(parts, shared, tmp_path):
    seq = shared("data", *parts)
    cli_rrd, cli_txt = tmp_path / "cli.rrd", tmp_path / "cli.txt"
    res = CliRunner().invoke(app, ["run", str(seq), "-o", str(cli_rrd), "--results", str(cli_txt), "--no-images"])
    assert res.exit_code == 0, res.output
    src = open_sources(str(seq))[0]
    info = src.info
    cam = seq / "cam_para.txt"
    gmc = seq / "gmc.txt"
    online_rrd = tmp_path / "online.rrd"
    with OnlineTracker("depth", image_size=(info.width, info.height), fps=info.fps, camera=cam if cam.exists() else None,
                       gmc=gmc if gmc.exists() else None, record=online_rrd, name=info.name) as t:
        got = []
        for k, boxes in enumerate(_det_frames(seq, info.length), 1):
            tracks = t.update(boxes)
            assert tracks.shape[1] == 6 and t.last_record is not None and t.last_record.frame == k
            got += result_rows(k, tracks[:, 4], tracks[:, :4], tracks[:, 5])  # as run writes them: the same lines
    expected = cli_txt.read_text().splitlines()
    assert len(expected) > 100
    assert got == expected
    # the same recording: the same entities and the same tracks drawn on every frame; the run alone has the
    # ground truth, so only its events (ID switches found against it) are not in the online one
    mine, theirs = entity_paths(online_rrd), entity_paths(cli_rrd)
    assert mine <= theirs and all(p.startswith(("/events", "/why")) for p in theirs - mine), theirs - mine
    boxes = "world/camera/image/tracks"
    drawn = component_by_frame(online_rrd, boxes, "Boxes2D:class_ids")
    assert len(drawn) > 100 and drawn == component_by_frame(cli_rrd, boxes, "Boxes2D:class_ids")


def test_plain_boxes_scores_and_classes(tmp_path):
    """(N, 4) and (N, 5) boxes track; a class column tracks each class apart, with ids unique across classes."""
    walk = [np.array([[100 + 5 * k, 100, 140 + 5 * k, 200], [400 - 5 * k, 120, 440 - 5 * k, 220]], float) for k in range(12)]
    plain = OnlineTracker("sort2d", image_size=(640, 480))
    for b in walk:
        out = plain.update(b)
    assert out.shape == (2, 6) and set(out[:, 4]) == {1, 2} and (out[:, 5] == 1.0).all()
    by_class = OnlineTracker("sort2d", image_size=(640, 480))
    for b in walk:
        # both boxes as class 0 in one tracker, and the same two as class 7 in another: four tracks, four ids
        both = np.vstack([np.column_stack([b, np.full(2, 0.9), np.zeros(2)]), np.column_stack([b, np.full(2, 0.8), np.full(2, 7)])])
        out = by_class.update(both)
    assert out.shape == (4, 6) and len(set(out[:, 4])) == 4
    assert set(by_class.records) == {0, 7}
    np.testing.assert_allclose(out[out[:, 5] == 0.9, :4], out[out[:, 5] == 0.8, :4])  # each class tracked the same boxes
    with pytest.raises(ValueError, match="same columns"):
        by_class.update(walk[0])
    with pytest.raises(ValueError, match=r"box 1: x2 <= x1"):
        plain.update(np.array([[0, 0, 10, 10], [5, 5, 5, 9]], float))
    with pytest.raises(ValueError, match="NaN"):
        plain.update(np.array([[0, 0, np.nan, 10]]))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        plain.update(np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="frames must come in order"):
        plain.update(walk[0], frame=3)


def test_supervision_detections_in_and_out():
    sv = pytest.importorskip("supervision", reason="supervision is the [peers] extra")
    t = OnlineTracker("depth", image_size=(640, 480))
    for k in range(10):
        xyxy = np.array([[100 + 4 * k, 100, 140 + 4 * k, 220], [400, 120, 450, 240]], float)
        dets = sv.Detections(xyxy=xyxy, confidence=np.array([0.9, 0.8]), class_id=np.array([0, 0]))
        out = t.update(dets)
    assert isinstance(out, sv.Detections) and len(out) == 2
    assert len(set(out.tracker_id.tolist())) == 2 and set(out.class_id.tolist()) == {0}
    np.testing.assert_allclose(np.sort(out.confidence), [0.8, 0.9])


def test_the_readme_loop_runs(tmp_path, monkeypatch):
    """The README's "Use from Python" block, run as written, writes a recording that reads back."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Use from Python.*?```python\n(.*?)```", text, re.S)
    assert block is not None, "README has no 'Use from Python' section with a python block"
    monkeypatch.chdir(tmp_path)
    exec(compile(block.group(1), "README.md", "exec"), {})
    rec = tmp_path / "online.rrd"
    assert rec.exists() and "/world/camera/image/tracks" in entity_paths(rec)
