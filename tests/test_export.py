"""``export``: a lane's camera view of a real recording as a video, read back with OpenCV."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    rec = tmp_path_factory.mktemp("export") / "c.rrd"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d,depth", "-o", str(rec)])
    assert r.exit_code == 0, r.output
    return rec


def _frames(path) -> list[np.ndarray]:
    v = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, f = v.read()
        if not ok:
            return out
        out.append(f)


def _red_near(frame: np.ndarray, u: float, v: float, r: int = 30) -> int:
    """Pixels of the ID-switch marker's red (BGR) in a window around (u, v)."""
    win = frame[max(0, int(v) - r):int(v) + r, max(0, int(u) - r):int(u) + r].astype(int)
    return int(((win[..., 2] > 190) & (win[..., 1] < 100) & (win[..., 0] < 100)).sum())


def test_an_exported_clip_shows_the_id_switch_where_and_when_it_happened(comparison, tmp_path):
    switch = next(json.loads(line) for line in runner.invoke(app, ["events", str(comparison), "--kind", "id_switch", "--json", "--tracker", "sort2d"]).output.splitlines()
                  if line.startswith("{"))
    f = switch["frame"]
    out = tmp_path / "clip.avi"
    r = runner.invoke(app, ["export", str(comparison), "--lane", "sort2d", "--frames", f"{f - 8}:{f + 8}", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert f"17 frames ({f - 8}-{f + 8}) of sort2d, 768x576" in r.output
    frames = _frames(out)
    assert len(frames) == 17 and frames[0].shape == (576, 768, 3)
    before, at = frames[0], frames[8]
    assert _red_near(at, switch["u"], switch["v"]) > 40  # the marker is drawn on the frame of the switch ...
    assert _red_near(before, switch["u"], switch["v"]) < _red_near(at, switch["u"], switch["v"]) / 4  # ... and not before it
    assert not np.array_equal(frames[0], frames[1])  # real frames, moving people


def test_mp4_and_the_whole_run(comparison, tmp_path):
    out = tmp_path / "all.mp4"
    r = runner.invoke(app, ["export", str(comparison), "--lane", "depth", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "90 frames (1-90) of depth" in r.output and len(_frames(out)) == 90


@pytest.mark.parametrize("args, message", [
    (["--lane", "nope"], "no lane 'nope'; it holds depth, sort2d"),
    ([], "holds the lanes depth, sort2d; choose one with --lane"),
    (["--lane", "depth", "--frames", "500:600"], "outside the recording's"),
    (["--frames", "a:b"], "expected A:B"),
    (["-o", "clip.gif"], "give a .mp4 or .avi name"),
])
def test_export_mistakes_are_one_line(comparison, tmp_path, args, message):
    if "-o" not in args:
        args = args + ["-o", str(tmp_path / "x.mp4")]
    r = runner.invoke(app, ["export", str(comparison), *args])
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output, r.output


def test_a_file_that_is_not_a_recording(tmp_path):
    bad = tmp_path / "x.rrd"
    bad.write_bytes(b"not a recording at all")
    r = runner.invoke(app, ["export", str(bad), "-o", str(tmp_path / "x.mp4")])
    assert r.exit_code == 2 and str(bad) in r.output
