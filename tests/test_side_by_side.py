"""``run`` on a folder of sequences with ``--jobs``: the same outputs one after another and side by side,
failures and interrupts handled as in a single run."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.recording import layout as L
from sort3d_viz.recording.readback import component_by_frame
from sort3d_viz.sources.motchallenge import MOTSequence

from .conftest import ctrl_c_reaches

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


def _sequences(folder: Path, scenes: list[tuple[str, int]], scene_folder: Callable[..., Path], repeat: int = 1) -> Path:
    """MOTChallenge folders of synthetic scenes without their frames; ``repeat`` chains a scene that many
    times (frames and identities shifted), for a run long enough to interrupt."""
    for scene, seed in scenes:
        seq = folder / f"{scene}-{seed}"
        scene_folder(scene, seq, seed=seed)
        shutil.rmtree(seq / "img1")
        shutil.rmtree(seq / "depth")
        if repeat > 1:
            length = MOTSequence(seq).info.length
            for sub in ("det/det.txt", "gt/gt.txt"):
                rows = np.loadtxt(seq / sub, delimiter=",", ndmin=2)
                parts = []
                for k in range(repeat):
                    r = rows.copy()
                    r[:, 0] += k * length
                    if sub.startswith("gt"):
                        r[:, 1] += k * 10_000
                    parts.append(r)
                np.savetxt(seq / sub, np.concatenate(parts), delimiter=",", fmt="%.6g")
            ini = (seq / "seqinfo.ini").read_text().replace(f"seqLength={length}", f"seqLength={length * repeat}")
            (seq / "seqinfo.ini").write_text(ini)
    return folder


@pytest.fixture(scope="module")
def three(tmp_path_factory, scene_folder) -> Path:
    return _sequences(tmp_path_factory.mktemp("seqs"), [("crossing", 1), ("crowd", 2), ("long-occlusion", 3)], scene_folder)


def test_side_by_side_gives_the_same_results_tables_and_recordings(three, tmp_path):
    outputs = {}
    for jobs in ("1", "2"):
        rec, res = tmp_path / f"rec{jobs}", tmp_path / f"res{jobs}"
        r = runner.invoke(app, ["run", str(three), "-t", "sort2d,depth", "--jobs", jobs, "-o", str(rec), "--results", str(res)])
        assert r.exit_code == 0, r.output
        # (a recording's size is not the same to the byte run to run: Rerun batches its direct rows by time)
        printed = re.sub(r"\(\d+\.\d MB\)", "(N MB)", r.stdout.replace(str(rec), "REC").replace(str(res), "RES"))
        outputs[jobs] = (printed, rec, res)
    (out1, rec1, res1), (out2, rec2, res2) = outputs["1"], outputs["2"]
    assert out1 == out2 and out1.count("ID switches") == 3  # the same tables, in the sources' order
    names = sorted(p.name for p in res1.iterdir())
    assert len(names) == 6 and names == sorted(p.name for p in res2.iterdir())
    for name in names:
        assert (res1 / name).read_bytes() == (res2 / name).read_bytes(), name
    for rrd in sorted(rec1.glob("*.rrd")):
        for lane in ("sort2d", "depth"):
            tracks = L.lane_path(lane, L.TRACKS_2D)
            frames = component_by_frame(rec2 / rrd.name, tracks, "Boxes2D:class_ids")
            assert frames and frames == component_by_frame(rrd, tracks, "Boxes2D:class_ids")


def test_a_sequence_that_fails_gives_its_one_line_error_and_the_others_complete(three, tmp_path):
    res = tmp_path / "res"
    (res / "crowd-2.txt").mkdir(parents=True)  # the crowd's results file cannot be written
    r = runner.invoke(app, ["run", str(three), "-t", "sort2d", "--jobs", "2", "-o", str(tmp_path / "rec"), "--results", str(res)])
    assert r.exit_code == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "crowd-2.txt" in errors[0] and "Traceback" not in r.output
    # the others ran (or were never begun), and what they wrote is whole
    for name in ("crossing-1.txt", "long-occlusion-3.txt"):
        if (res / name).exists():
            assert (res / name).read_text().count("\n") > 50


def test_jobs_must_not_be_negative(three):
    r = runner.invoke(app, ["run", str(three), "--jobs", "-1"])
    assert r.exit_code == 2 and "--jobs -1" in r.stderr


@pytest.fixture(scope="module")
def long_three(tmp_path_factory, scene_folder) -> Path:
    """Three sequences of the crowd chained 60 times: long enough to be stopped part-way however slowly the
    workers start (on a loaded machine, 20 let one finish before the second had begun)."""
    return _sequences(tmp_path_factory.mktemp("long"), [("crowd", 1), ("crowd", 2), ("crowd", 3)], scene_folder, repeat=60)


def _ignore_ctrl_c() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a shell's & starts a command


def _started(seqs: Path, rec: Path, ctrl_c: bool = True) -> subprocess.Popen:
    """``run`` on two workers in its own process group, returned once both are writing their recordings."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "sort3d_viz.cli", "run", str(seqs), "--jobs", "2", "--no-depth", "-o", str(rec)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=ctrl_c_reaches if ctrl_c else _ignore_ctrl_c,
    )
    deadline = time.monotonic() + 120
    while len(list(rec.glob("*.partial.*"))) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(1.0)  # a few hundred frames into each
    return proc


def _sequences_begun(rec: Path) -> set[str]:
    """The sequences with a recording in ``rec``, whole, partial or interrupted."""
    return {p.name.split(".")[0] for p in rec.glob("*.rrd")}


@pytest.mark.skipif(sys.platform == "win32", reason="process groups and POSIX signals")
@pytest.mark.parametrize("how", ["ctrl-c", "sigterm to the main process alone"])
def test_ctrl_c_keeps_each_running_sequence_as_interrupted_and_starts_no_more(long_three, tmp_path, how):
    rec = tmp_path / "rec"
    proc = _started(long_three, rec)
    begun = _sequences_begun(rec)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole group
    else:
        proc.send_signal(signal.SIGTERM)  # kill, timeout, a scheduler: the workers hear it from the main process
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    length = MOTSequence(long_three / "crowd-1").info.length
    kept = sorted(rec.glob("*.interrupted.rrd"))
    # both were running when the signal came (a first one may still have ended in the moment before it)
    assert 1 <= len(kept) <= 2 and len(begun) == 2, (err, begun, sorted(p.name for p in rec.iterdir()))
    for path in kept:
        frames = component_by_frame(path, L.TRACKS_2D, "Boxes2D:class_ids")
        assert 0 < max(frames) < length
    assert _sequences_begun(rec) == begun  # none began after the signal
    assert not list(rec.glob("*.partial.*"))


@pytest.mark.skipif(sys.platform == "win32", reason="process groups and POSIX signals")
def test_a_ctrl_c_the_command_was_started_ignoring_stays_ignored_in_its_workers(long_three, tmp_path):
    """As a single run does: the workers took Ctrl-C whatever the command's own, so they ended as interrupted while
    the command went on and started the next sequence. SIGTERM still ends them all."""
    rec = tmp_path / "rec"
    proc = _started(long_three, rec, ctrl_c=False)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(1.0)
    assert proc.poll() is None and not list(rec.glob("*.interrupted.rrd")), sorted(p.name for p in rec.iterdir())
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert len(list(rec.glob("*.interrupted.rrd"))) == 2 and _sequences_begun(rec) == {"crowd-1-depth", "crowd-2-depth"}


@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL")
def test_a_worker_killed_outright_gives_one_line_naming_what_did_not_finish(long_three, tmp_path):
    psutil = pytest.importorskip("psutil")
    rec = tmp_path / "rec"
    proc = _started(long_three, rec)
    workers = psutil.Process(proc.pid).children()
    assert len(workers) == 2
    workers[0].kill()  # SIGKILL, as the out-of-memory killer does
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "a worker process died" in lines[0] and "crowd-3" in lines[0]
    assert "Traceback" not in err
