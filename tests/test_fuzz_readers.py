"""Readers against mutated files: truncated, byte-flipped, lines dropped or doubled (seeded).

Every file a user hands us is mutated a hundred ways; reading the whole source must then either
work or stop with the reader's own error naming that file — never another exception (a traceback
for the user). The formats: det.txt, gt.txt, seqinfo.ini, camera.json, cam_para.txt, gmc.txt,
camera poses, KITTI calibration, detections, labels and ego poses, results files, TOML sweep
grids and ``.rrd`` recordings (through ``sort3d-viz events``, which must answer in one line).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.errors import SequenceError
from sort3d_viz.sources import open_sources
from sort3d_viz.sources.results import read_results
from sort3d_viz.sweep import SweepError, load_grid

CASES = 100  #: mutations per format
runner = CliRunner()


def mutate(data: bytes, rng: np.random.Generator) -> bytes:
    """One seeded mutation: truncate, flip bytes, put a troublesome token in, or drop or double a line."""
    kind = rng.integers(5)
    if kind == 0 or not data:
        return data[: int(rng.integers(0, len(data) + 1))]
    b = bytearray(data)
    if kind == 1:
        for _ in range(int(rng.integers(1, 5))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
        return bytes(b)
    if kind == 2:
        token = [b",", b".", b"-", b"e", b"\n", b"\x00", b"nan", b"inf", b"1e999", b"  ", b"-1", b"0"][int(rng.integers(12))]
        at = int(rng.integers(len(b)))
        return bytes(b[:at] + token + b[at + int(rng.integers(0, 3)):])
    lines = data.split(b"\n")
    i = int(rng.integers(len(lines)))
    if kind == 3:
        del lines[i]
    else:
        lines.insert(i, lines[i])
    return b"\n".join(lines)


def read_all(spec: Path) -> None:
    """What ``run`` does with a source before tracking: open it and read every frame."""
    for src in open_sources(str(spec)):
        for _ in src.frames():
            pass


def _sequence(folder: Path, scene: str, scene_folder: Callable[..., Path]) -> Path:
    """A synthetic scene written as a MOTChallenge sequence, without its frames and depth maps (the files are what is fuzzed)."""
    scene_folder(scene, folder)
    shutil.rmtree(folder / "img1")
    shutil.rmtree(folder / "depth")
    (folder / "gt" / "gt_camera3d.txt").unlink(missing_ok=True)
    return folder


@pytest.fixture(scope="module")
def mot(tmp_path_factory, scene_folder) -> Path:
    """A MOTChallenge sequence with every optional file: a panning camera (poses, gmc.txt, camera.json)."""
    return _sequence(tmp_path_factory.mktemp("mot") / "panning", "panning", scene_folder)


@pytest.fixture(scope="module")
def ucmc(tmp_path_factory, scene_folder) -> Path:
    """A sequence calibrated by UCMCTrack's cam_para.txt instead of camera.json."""
    seq = _sequence(tmp_path_factory.mktemp("ucmc") / "crossing", "crossing", scene_folder)
    (seq / "camera.json").unlink()
    (seq / "cam_para.txt").write_text(
        "RotationMatrices\n1 0 0\n0 0 -1\n0 1 0\n\nTranslationVectors\n0 1500 8000\n\nIntrinsicMatrix\n800 0 480\n0 800 270\n0 0 1\n"
    )
    return seq


@pytest.fixture(scope="module")
def kitti(tmp_path_factory) -> Path:
    """A one-sequence KITTI training root: calibration, PointRCNN detections, labels, ego poses."""
    root = tmp_path_factory.mktemp("kitti")
    for sub in ("calib", "det_pointrcnn_Pedestrian", "label_02", "ego_poses_orbslam3"):
        (root / sub).mkdir()
    (root / "calib" / "0000.txt").write_text("P0: " + " ".join(["0"] * 12) + "\nP2: 721.5 0 609.5 44.8 0 721.5 172.8 0.2 0 0 1 0.003\n")
    det, lab, poses = [], [], []
    for k in range(20):
        for i in range(3):
            x = 300 + 200 * i + 3 * k
            det.append(f"{k},1,{x},150,{x + 40},260,{3.0 - i * 0.1},1.7,0.6,0.8,{-2 + 2 * i},1.6,{10 + i},0.1,0.2")
            lab.append(f"{k} {i} Pedestrian 0 0 0.1 {x} 150 {x + 40} 260 1.7 0.6 0.8 {-2 + 2 * i} 1.6 {10 + i} 0.1")
        poses.append(" ".join(str(v) for v in [1, 0, 0, 0.1 * k, 0, 1, 0, 0, 0, 0, 1, 0.5 * k]))
    (root / "det_pointrcnn_Pedestrian" / "0000.txt").write_text("\n".join(det) + "\n")
    (root / "label_02" / "0000.txt").write_text("\n".join(lab) + "\n")
    (root / "ego_poses_orbslam3" / "0000.txt").write_text("\n".join(poses) + "\n")
    return root


def _fuzz(target: Path, load: Callable[[], object], errors: tuple[type[BaseException], ...], seed: int) -> dict[str, int]:
    """Mutate ``target`` CASES times, loading after each; the file is restored at the end."""
    original = target.read_bytes()
    rng = np.random.default_rng(seed)
    outcome = {"read": 0, "refused": 0}
    try:
        for case in range(CASES):
            target.write_bytes(mutate(original, rng))
            try:
                load()
            except errors as exc:
                assert target.name in str(exc) or target.parent.name in str(exc), f"case {case}: the error does not name {target.name}: {exc}"
                outcome["refused"] += 1
            else:
                outcome["read"] += 1
    finally:
        target.write_bytes(original)
    return outcome


MOT_FILES = ["det/det.txt", "gt/gt.txt", "seqinfo.ini", "camera.json", "gmc.txt", "camera_poses.txt"]


@pytest.mark.parametrize("name", MOT_FILES)
def test_mutated_mot_files_are_read_or_refused_naming_the_file(mot, name):
    seen = _fuzz(mot / name, lambda: read_all(mot), (SequenceError,), seed=MOT_FILES.index(name))
    assert seen["refused"] > 0  # the mutations do reach the reader's checks


def test_mutated_cam_para_is_read_or_refused_naming_the_file(ucmc):
    seen = _fuzz(ucmc / "cam_para.txt", lambda: read_all(ucmc), (SequenceError,), seed=11)
    assert seen["refused"] > 0


KITTI_FILES = ["calib/0000.txt", "det_pointrcnn_Pedestrian/0000.txt", "label_02/0000.txt", "ego_poses_orbslam3/0000.txt"]


@pytest.mark.parametrize("name", KITTI_FILES)
def test_mutated_kitti_files_are_read_or_refused_naming_the_file(kitti, name):
    seen = _fuzz(kitti / name, lambda: read_all(kitti), (SequenceError,), seed=20 + KITTI_FILES.index(name))
    assert seen["refused"] > 0


def test_mutated_results_files_are_read_or_refused_naming_the_file(mot, tmp_path):
    res = tmp_path / "res.txt"
    rows = [f"{k},{i},{100 + 10 * i + k:.2f},{200:.2f},40.00,100.00,0.900,-1,-1,-1" for k in range(1, 60) for i in range(1, 4)]
    res.write_text("\n".join(rows) + "\n")
    seen = _fuzz(res, lambda: read_results(res, 90), (SequenceError,), seed=30)
    assert seen["refused"] > 0


def test_mutated_sweep_grids_are_read_or_refused_naming_the_file(mot, tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text(f'sources = ["{mot}"]\n\n[[trackers]]\nname = "sort2d"\n\n[[trackers]]\nname = "depth"\ndepth = ["auto", "none"]\nmax_age_seconds = [1.0, 1.5]\n')
    seen = _fuzz(grid, lambda: load_grid(grid), (SweepError,), seed=31)
    assert seen["refused"] > 0


def test_mutated_recordings_give_one_line_from_events(tmp_path):
    rec = tmp_path / "r.rrd"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "-o", str(rec), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    original = rec.read_bytes()
    rng = np.random.default_rng(32)
    codes = []
    try:
        for case in range(CASES // 2):
            rec.write_bytes(mutate(original, rng))
            r = runner.invoke(app, ["events", str(rec)])
            assert r.exit_code in (0, 2), (case, r.output[-500:])
            assert r.exception is None or isinstance(r.exception, SystemExit), (case, repr(r.exception))
            if r.exit_code == 2:
                assert len([line for line in r.output.splitlines() if line.startswith("error:")]) == 1 and "r.rrd" in r.output
            codes.append(r.exit_code)
    finally:
        rec.write_bytes(original)
    assert 2 in codes


def _crash(path: Path) -> None:
    """What Rerun's reader does on some damaged files: a panic in its own thread aborts the process."""
    os.abort()


def _refuse(path: Path) -> None:
    raise RuntimeError("bad chunk header")


def test_a_reader_that_crashes_on_a_recording_is_one_error_naming_it_not_a_dead_process(tmp_path):
    """Reading happens in a child process: an abort there (SIGABRT) or an error is a DamagedRecording naming the file."""
    from sort3d_viz.recording.readback import DamagedRecording, event_rows, read_isolated

    rec = tmp_path / "r.rrd"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "-o", str(rec), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    with pytest.raises(DamagedRecording, match=r"r\.rrd: .*crashed on it: killed by SIGABRT"):
        read_isolated(_crash, rec)
    with pytest.raises(DamagedRecording, match=r"r\.rrd: not a readable Rerun recording \(RuntimeError: bad chunk header\)"):
        read_isolated(_refuse, rec)
    assert read_isolated(event_rows, rec) == event_rows(rec) != []  # the child's answer is the reader's own
