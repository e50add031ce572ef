"""Injected faults: runs killed with SIGKILL or stopped with SIGTERM at random moments, and a disk that fills up.

Whatever happens, the earlier outputs at the target are untouched, the run's own recording reads
back frame by frame up to where it got, and its results file holds whole rows only.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.recording.readback import component_rows

runner = CliRunner()


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _earlier_run(folder: Path) -> dict[str, str]:
    """A complete run at the target first: what no later run may damage."""
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "--no-depth", "-o", str(folder / "x.rrd"), "--results", str(folder / "x.txt")])
    assert r.exit_code == 0, r.output
    return {name: _digest(folder / name) for name in ("x.rrd", "x.txt")}


def _whole_rows(path: Path) -> int:
    """The number of rows of a results file, asserting that each is whole (ten fields and its newline)."""
    text = path.read_text()
    assert text == "" or text.endswith("\n"), "a half-written last row"
    lines = text.splitlines()
    assert all(len(line.split(",")) == 10 for line in lines)
    return len(lines)


def _frames_read_back(path: Path) -> list[int]:
    return sorted({f for f, _ in component_rows(path, "stats/detections", "Scalars:scalars")})


def _start(folder: Path) -> subprocess.Popen:
    """A long run (the crowd scene played at its frame rate) onto the same target as the earlier run."""
    return subprocess.Popen(
        [sys.executable, "-m", "sort3d_viz.cli", "run", "synthetic:crowd", "-t", "sort2d", "--realtime", "-o", str(folder / "x.rrd"), "--results", str(folder / "x.txt")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def _started(folder: Path, run: subprocess.Popen) -> None:
    """Wait for the run's start-up to end: its own results file appears as it tracks the first frame."""
    deadline = time.monotonic() + 60
    while not list(folder.glob(f"x.partial.{run.pid}-*.txt")) and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_run_killed_at_a_random_moment_keeps_the_earlier_outputs_and_whole_rows(tmp_path, seed):
    before = _earlier_run(tmp_path)
    run = _start(tmp_path)
    _started(tmp_path, run)
    time.sleep(float(np.random.default_rng(seed).uniform(0.0, 6.0)))  # then frames at 10/s: anywhere in its first 60
    run.send_signal(signal.SIGKILL)
    run.communicate(timeout=30)
    assert {name: _digest(tmp_path / name) for name in before} == before
    # what a SIGKILL leaves: the run's own files, named after its process, never renamed
    (partial_rrd,), (partial_txt,) = tmp_path.glob(f"x.partial.{run.pid}-*.rrd"), tmp_path.glob(f"x.partial.{run.pid}-*.txt")
    frames = _frames_read_back(partial_rrd)
    assert frames == list(range(1, len(frames) + 1))  # every frame up to the last flushed batch
    _whole_rows(partial_txt)


def test_sigterm_stops_a_run_as_ctrl_c_does(tmp_path):
    before = _earlier_run(tmp_path)
    run = _start(tmp_path)
    _started(tmp_path, run)
    time.sleep(2.0)
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert {name: _digest(tmp_path / name) for name in before} == before
    frames = _frames_read_back(tmp_path / "x.interrupted.rrd")
    assert frames and frames == list(range(1, len(frames) + 1))  # the interrupted run flushed all it had
    assert _whole_rows(tmp_path / "x.interrupted.txt") > 0
    assert not list(tmp_path.glob("*.partial.*"))


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs (needs root and permission to mount; skipped with the reason otherwise)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip() or r.returncode}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


@pytest.mark.parametrize("scene", ["crossing", "crowd"])
def test_a_full_disk_stops_the_run_with_one_line_and_keeps_the_earlier_recording(small_disk, scene):
    before = _earlier_run(small_disk)
    # With frames and depth maps the recording needs far more than the disk has left.
    r = subprocess.run([sys.executable, "-m", "sort3d_viz.cli", "run", f"synthetic:{scene}", "-t", "sort2d", "-o", str(small_disk / "x.rrd"),
                        "--results", str(small_disk / "x.txt")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "x.rrd" in errors[0] and "no space" in errors[0].lower(), r.stderr[-2000:]
    assert {name: _digest(small_disk / name) for name in before} == before
    assert not list(small_disk.glob("*.partial.*"))  # nothing left half-renamed
    frames = _frames_read_back(small_disk / "x.failed.rrd")  # readable: cut back to its whole messages
    assert frames == list(range(1, len(frames) + 1))  # the batches that fitted (none, when the first did not)


def test_a_recording_cut_off_anywhere_reads_back_its_whole_frames(tmp_path):
    rec = tmp_path / "x.rrd"
    r = runner.invoke(app, ["run", "synthetic:crowd", "-t", "sort2d", "--no-images", "--no-depth", "-o", str(rec)])
    assert r.exit_code == 0, r.output
    data = rec.read_bytes()
    full = _frames_read_back(rec)
    rng = np.random.default_rng(5)
    cut = tmp_path / "cut.rrd"
    shorter = 0
    for at in [len(data) // 4, *sorted(rng.integers(len(data) // 3, len(data), 5))]:
        cut.write_bytes(data[:at])  # what a SIGKILL or a full disk mid-write leaves
        frames = _frames_read_back(cut)
        assert frames == full[: len(frames)], at
        shorter += len(frames) < len(full)
    assert shorter  # the cuts do lose frames: these are not all cuts of the footer


def test_reading_a_cut_off_recording_leaves_no_copy_behind(tmp_path):
    """The whole-message copy of a cut-off file is made by the command, which removes it when it ends; made in
    the child that reads it, it stayed in the temporary folder after every ``events``, ``diff`` or ``view``."""
    rec = tmp_path / "x.rrd"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "--no-depth", "-o", str(rec)])
    assert r.exit_code == 0, r.output
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(rec.read_bytes()[: rec.stat().st_size // 2])
    temp = tmp_path / "temp"
    temp.mkdir()
    done = subprocess.run([sys.executable, "-m", "sort3d_viz.cli", "events", str(cut)], capture_output=True, text=True,
                          env={**os.environ, "TMPDIR": str(temp)}, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "events" in done.stderr, done.stderr  # it read the file (a count of what it found)
    assert [p.name for p in temp.iterdir() if p.name.startswith("sort3d-viz-")] == []


def test_the_viewer_opens_a_cut_off_recording_through_its_whole_messages(tmp_path, headless_viewer):
    from sort3d_viz.recording.framing import readable

    rec = tmp_path / "x.rrd"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "--no-depth", "-o", str(rec)])
    assert r.exit_code == 0, r.output
    data = rec.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: len(data) * 2 // 3])
    viewer = headless_viewer.client
    viewer.open(str(readable(cut)))
    time.sleep(2)
    state = viewer.get_state()
    assert readable(cut) != cut and readable(rec) == rec
    frame = next(t for t in state.recordings[0].timelines if t.name == "frame")
    assert frame.start == 1 and frame.end >= 1


def test_events_and_diff_read_a_recording_cut_off_mid_run(tmp_path, shared):
    """A killed run's file is a prefix: its lanes are in it from the first frame, so events and diff read what it holds."""
    seq = shared("data", "MOT15", "train", "PETS09-S2L1")
    full = tmp_path / "full.rrd"
    r = CliRunner().invoke(app, ["run", str(seq), "-t", "sort2d,depth", "--no-images", "--no-depth", "-o", str(full)])
    assert r.exit_code == 0, r.output
    listed = lambda p: [json.loads(x) for x in CliRunner().invoke(app, ["events", str(p), "--json"]).output.splitlines() if x.startswith("{")]  # noqa: E731
    whole = listed(full)
    data = full.read_bytes()
    for share in (0.1, 0.5, 0.9):
        cut = tmp_path / f"cut{int(share * 100)}.rrd"
        cut.write_bytes(data[: int(len(data) * share)])
        r = CliRunner().invoke(app, ["events", str(cut)])
        assert r.exit_code == 0 and "holds no tracker lanes" not in r.output, (share, r.output)
        got = listed(cut)
        assert all(e in whole for e in got), share  # what a prefix holds is what the whole run said
        d = CliRunner().invoke(app, ["diff", str(cut), "--lane-a", "sort2d", "--lane-b", "depth"])
        assert d.exit_code == 0, (share, d.output)
    assert len(listed(tmp_path / "cut90.rrd")) > len(whole) / 2  # most of the run is in 90 % of the file


def test_events_reads_a_recording_under_a_temporary_folder_too_deep_for_a_unix_socket(tmp_path):
    """The reading child's fork server binds a socket under TMPDIR; past AF_UNIX's 107 bytes it cannot, and the
    command read nothing and printed a traceback. It now spawns the child instead and reads the file."""
    rec = tmp_path / "x.rrd"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "--no-depth", "-o", str(rec)])
    assert r.exit_code == 0, r.output
    temp = tmp_path / ("t" * 120)
    temp.mkdir()
    done = subprocess.run([sys.executable, "-m", "sort3d_viz.cli", "events", str(rec), "--json"], capture_output=True,
                          text=True, env={**os.environ, "TMPDIR": str(temp)}, timeout=120)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    listed = CliRunner().invoke(app, ["events", str(rec), "--json"])
    assert done.stdout == listed.stdout and done.stdout.count("{") > 0
