"""Every kind of input, and every kind of bad input: one clear line naming the file, exit 2."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.recording.readback import component_by_frame, component_rows
from sort3d_viz.sources.synthetic import SyntheticSource
from sort3d_viz.sources.video import VideoSource

runner = CliRunner()


@pytest.fixture(scope="module")
def sequence(tmp_path_factory, scene_folder) -> Path:
    folder = tmp_path_factory.mktemp("seq") / "crossing"
    scene_folder("crossing", folder)
    return folder


def _copy(sequence: Path, tmp_path: Path) -> Path:
    import shutil

    dst = tmp_path / "seq"
    shutil.copytree(sequence, dst)
    return dst


def _error(args) -> str:
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    lines = [line for line in r.output.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in r.output
    return lines[0]


@pytest.mark.parametrize("index, line, message", [
    (3, "4,-1,10,20,30", "det.txt:4: expected at least 7 columns"),
    (0, "1,-1,nan,20,30,60,0.9,-1,-1,-1", "det.txt:1: NaN"),
], ids=["too-few-columns", "nan"])
def test_bad_det_file_lines_are_named_by_file_and_line(sequence, tmp_path, index, line, message):
    seq = _copy(sequence, tmp_path)
    lines = (seq / "det" / "det.txt").read_text().splitlines()
    lines[index] = line
    (seq / "det" / "det.txt").write_text("\n".join(lines) + "\n")
    assert message in _error(["run", str(seq), "-o", str(tmp_path / "x.rrd")])


def test_missing_corrupt_and_wrongly_sized_frames_are_named(sequence, tmp_path):
    seq = _copy(sequence, tmp_path)
    (seq / "img1" / "000007.jpg").unlink()
    msg = _error(["run", str(seq), "-o", str(tmp_path / "a.rrd")])
    assert "000007.jpg" in msg and "frame 7" in msg
    (seq / "img1" / "000007.jpg").write_bytes(b"\xff\xd8 not really a jpeg")
    msg = _error(["run", str(seq), "-o", str(tmp_path / "b.rrd")])
    assert "000007.jpg" in msg and "unreadable" in msg
    cv2.imwrite(str(seq / "img1" / "000007.jpg"), np.zeros((100, 120, 3), np.uint8))
    msg = _error(["run", str(seq), "-o", str(tmp_path / "c.rrd")])
    assert "120x100" in msg and "seqinfo.ini says 768x576" in msg
    # The failed run keeps the frames before the bad one under a name of its own.
    frames = component_by_frame(tmp_path / "c.failed.rrd", "world/camera/image/tracks", "Boxes2D:class_ids")
    assert max(frames) == 6


def test_bad_depth_images_are_named(sequence, tmp_path):
    seq = _copy(sequence, tmp_path)
    cv2.imwrite(str(seq / "depth" / "000003.png"), np.zeros((576, 768, 3), np.uint8))
    msg = _error(["run", str(seq), "-o", str(tmp_path / "d.rrd")])
    assert "000003.png" in msg and "16-bit" in msg


def test_frames_without_detections_just_coast(sequence, tmp_path):
    seq = _copy(sequence, tmp_path)
    rows = [line for line in (seq / "det" / "det.txt").read_text().splitlines() if not 30 <= int(line.split(",")[0]) <= 34]
    (seq / "det" / "det.txt").write_text("\n".join(rows) + "\n")
    r = runner.invoke(app, ["run", str(seq), "-o", str(tmp_path / "e.rrd")])
    assert r.exit_code == 0, r.output
    labels = component_by_frame(tmp_path / "e.rrd", "world/camera/image/tracks", "Boxes2D:class_ids")
    assert all(labels.get(k, []) == [] for k in range(30, 35))
    assert labels[40]


def test_depth_none_runs_the_2d_twin_and_sensor_depth_reads_depth_images(sequence, tmp_path):
    r = runner.invoke(app, ["run", str(sequence), "--depth", "none", "-o", str(tmp_path / "f.rrd")])
    assert r.exit_code == 0 and "none depth" in r.output
    assert component_by_frame(tmp_path / "f.rrd", "world/camera/scene/covariance", "Ellipsoids3D:half_sizes") == {}
    r = runner.invoke(app, ["run", str(sequence), "-o", str(tmp_path / "g.rrd")])
    assert r.exit_code == 0 and "sensor depth" in r.output
    assert component_by_frame(tmp_path / "g.rrd", "world/camera/scene/covariance", "Ellipsoids3D:half_sizes")


def test_a_folder_of_sequences_runs_each(sequence, tmp_path):
    import shutil

    root = tmp_path / "many"
    for name in ("a", "b"):
        shutil.copytree(sequence, root / name, ignore=shutil.ignore_patterns("img1", "depth"))
        seqinfo = (sequence / "seqinfo.ini").read_text().replace(f"name={sequence.name}", f"name={name}")
        assert f"name={name}" in seqinfo
        (root / name / "seqinfo.ini").write_text(seqinfo)
    r = runner.invoke(app, ["run", str(root), "-o", str(tmp_path / "recs"), "--results", str(tmp_path / "res")])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "res").iterdir()) == ["a.txt", "b.txt"]
    assert len(list((tmp_path / "recs").glob("*.rrd"))) == 2


def test_frames_only_use_the_shipped_detector(sequence, tmp_path):
    seq = _copy(sequence, tmp_path)
    (seq / "det" / "det.txt").unlink()
    r = runner.invoke(app, ["run", str(seq), "-o", str(tmp_path / "h.rrd"), "--no-images"])
    assert r.exit_code == 0, r.output
    assert "nanodet detections" in r.output
    assert "has no detections of its own" in _error(["run", str(seq), "--detector", "public"])


def test_a_detector_model_of_the_wrong_shape_is_a_user_error(sequence, tmp_path):
    pytest.importorskip("onnx", reason="building test graphs needs the onnx package")
    from .onnx_graphs import yolov8_like

    bad = yolov8_like(tmp_path / "wrong.onnx", np.zeros((3, 10), np.float32))
    assert "wrong.onnx" in _error(["run", str(sequence), "--detector", str(bad)])


def _video(path: Path, corrupt: int | None) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (96, 64))
    for k in range(12):
        writer.write(np.full((64, 96, 3), 20 * k, np.uint8))
    writer.release()
    if corrupt is not None:
        data = bytearray(path.read_bytes())
        starts = [i for i in range(len(data) - 1) if data[i] == 0xFF and data[i + 1] == 0xD8]
        data[starts[corrupt]:starts[corrupt] + 200] = b"\0" * 200
        path.write_bytes(bytes(data))
    return path


def test_one_unreadable_video_frame_is_a_warning_and_a_gap(tmp_path):
    video = _video(tmp_path / "clip.avi", corrupt=5)
    frames = list(VideoSource(video).frames())
    gaps = [f.index for f in frames if f.image is None]
    assert gaps == [6] and frames[5].warning and len(frames) >= 11
    r = runner.invoke(app, ["run", str(video), "-o", str(tmp_path / "v.rrd")])
    assert r.exit_code == 0, r.output
    warnings = [t for _, v in component_rows(tmp_path / "v.rrd", "events", "TextLog:text") for t in v if "unreadable" in t]
    assert warnings == [f"frame 6: {video}: frame 6 unreadable, skipped"]


def test_kitti_sequence_runs_with_its_own_depth_and_writes_kitti_rows(tmp_path, shared):
    det = shared("data", "KITTI", "tracking", "training", "det_pointrcnn_Pedestrian", "0001.txt")
    r = runner.invoke(app, ["run", str(det), "-o", str(tmp_path / "k.rrd"), "--results", str(tmp_path / "k.txt")])
    assert r.exit_code == 0, r.output
    assert "detections depth" in r.output
    rows = [line.split() for line in (tmp_path / "k.txt").read_text().splitlines()]
    assert rows and all(len(row) == 18 and row[2] == "Pedestrian" for row in rows)
    assert min(int(row[0]) for row in rows) >= 0


def test_each_source_says_what_it_offers_and_a_comparison_builds_detector_and_depth_once(sequence, monkeypatch, tmp_path):
    from sort3d_viz import runner as planning
    from sort3d_viz.sources.synthetic import SyntheticSource

    assert SyntheticSource("crossing").offers.depth == "gt" and SyntheticSource("crossing").offers.truth
    from sort3d_viz.sources.motchallenge import MOTSequence

    offers = MOTSequence(sequence).offers
    assert offers.detections and offers.images and offers.depth == "sensor" and offers.truth
    built = {"detector": 0, "depth": 0}
    real_detector, real_depth = planning.make_detector, planning.make_depth_source

    def count(kind, real):
        def wrapped(*args, **kwargs):
            built[kind] += 1
            return real(*args, **kwargs)
        return wrapped

    monkeypatch.setattr(planning, "make_detector", count("detector", real_detector))
    monkeypatch.setattr(planning, "make_depth_source", count("depth", real_depth))
    r = CliRunner().invoke(app, ["run", "synthetic:crossing", "-t", "sort2d,iou3d,depth", "--detector", "nanodet", "-o", str(tmp_path / "x.rrd"), "--no-images"])
    assert r.exit_code == 0, r.output
    assert built == {"detector": 1, "depth": 1}  # one ONNX session and one depth source for three lanes
