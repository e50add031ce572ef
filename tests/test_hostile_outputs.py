"""Hostile input: names from input files stay inside the output folder, two writers never share a file, limits hold."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.outputs import OutputError, StagedFile, safe_component
from sort3d_viz.recording.readback import component_by_frame, entity_paths
from sort3d_viz.recording import layout as L

from .conftest import ctrl_c_reaches

runner = CliRunner()

HOSTILE = ["../../../../escaped", "/tmp/sort3d-abs-escape", "a/../../b", "..", ".hidden", "x\\..\\y", "nul\0/../name"]


def _sequence(folder: Path, name: str) -> Path:
    """A tiny MOTChallenge sequence whose ``seqinfo.ini`` says ``name=``."""
    (folder / "det").mkdir(parents=True)
    (folder / "seqinfo.ini").write_text(
        f"[Sequence]\nname={name}\nimDir=img1\nframeRate=10\nseqLength=5\nimWidth=640\nimHeight=480\nimExt=.jpg\n")
    rows = [f"{f},-1,{100 + 3 * f},{100},40,100,0.9,-1,-1,-1" for f in range(1, 6)]
    (folder / "det" / "det.txt").write_text("\n".join(rows) + "\n")
    return folder


def _files_under(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("name", HOSTILE)
def test_a_sequence_name_cannot_write_outside_the_results_folder(tmp_path, name):
    seq = _sequence(tmp_path / "data" / "seq", name)
    out = tmp_path / "out"
    before = _files_under(tmp_path)
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d,depth", "--results", str(out / "res"), "-o", str(out / "r.rrd")])
    assert r.exit_code == 0, r.output
    written = _files_under(tmp_path) - before
    assert written and all(out in p.parents for p in written), written
    safe = safe_component(name)
    assert sorted(p.name for p in (out / "res").iterdir()) == sorted([f"{safe}-sort2d.txt", f"{safe}-depth.txt"])
    assert not list(Path("/tmp").glob("sort3d-abs-escape*"))


def test_safe_component_is_one_plain_name():
    for name in HOSTILE + ["a\0b", "", "MOT17-02-FRCNN"]:
        safe = safe_component(name)
        assert safe and "/" not in safe and "\0" not in safe and not safe.startswith(".")
        assert Path(safe).name == safe and safe not in (".", "..")
    assert safe_component("MOT17-02-FRCNN") == "MOT17-02-FRCNN"


def test_sequences_whose_names_differ_only_in_case_are_refused_in_one_line(tmp_path):
    _sequence(tmp_path / "data" / "one", "Dance")
    _sequence(tmp_path / "data" / "two", "dance")
    r = runner.invoke(app, ["run", str(tmp_path / "data"), "-t", "sort2d", "--results", str(tmp_path / "res"), "-o", str(tmp_path / "rec")])
    assert r.exit_code != 0
    assert len(r.output.strip().splitlines()) == 1 and "would both be written as" in r.output
    assert not (tmp_path / "res").exists()


def test_one_command_writing_one_file_twice_is_refused(tmp_path):
    same = tmp_path / "same.rrd"
    r = runner.invoke(app, ["run", "-t", "sort2d", "-o", str(same), "--results", str(same), "--no-images", "--no-depth"])
    assert r.exit_code == 2 and "this run writes it already" in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())  # nothing staged is left behind


def test_a_staged_file_never_follows_a_link_planted_at_its_name(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    first = StagedFile(tmp_path / "x.rrd")
    (tmp_path / "x.partial.rrd").symlink_to(victim)  # the name earlier versions staged under
    first.temp.write_bytes(b"recording")
    first.finish()
    assert victim.read_text() == "keep me" and (tmp_path / "x.rrd").read_bytes() == b"recording"
    with pytest.raises(OutputError):  # a live writer (this process) holds a target
        held = StagedFile(tmp_path / "y.rrd")
        StagedFile(tmp_path / "y.rrd")
    held.finish()
    # names planted after a live pid (1, and this process) or left by a run killed outright hold nothing:
    (tmp_path / "z.partial.1-1.rrd").symlink_to(victim)
    (tmp_path / f"z.partial.{os.getpid()}-999.rrd").write_bytes(b"left by a killed run")
    again = StagedFile(tmp_path / "z.rrd")
    again.temp.write_bytes(b"new")
    again.finish()
    assert (tmp_path / "z.rrd").read_bytes() == b"new" and victim.read_text() == "keep me"


def test_a_second_run_on_the_same_outputs_is_refused_and_the_first_completes(tmp_path):
    """Two real processes aimed at one recording and one results file."""
    rec, res = tmp_path / "x.rrd", tmp_path / "x.txt"
    cmd = [sys.executable, "-m", "sort3d_viz.cli", "run", "-t", "sort2d", "-o", str(rec), "--results", str(res), "--no-depth"]
    first = subprocess.Popen(cmd + ["synthetic:crowd", "--realtime"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob("x.partial.*.rrd")):
        assert first.poll() is None and time.monotonic() < deadline, "the first run never started writing"
        time.sleep(0.1)
    second = subprocess.run(cmd + ["synthetic:crossing"], capture_output=True, text=True, timeout=120)
    assert second.returncode == 2, second.stdout + second.stderr
    err = second.stderr.strip().splitlines()
    assert len(err) == 1 and f"another run (pid {first.pid}) is writing it" in err[0]
    first.terminate()  # SIGTERM: the first run completes what it tracked as .interrupted
    first.wait(timeout=60)
    kept = tmp_path / "x.interrupted.rrd"
    assert kept.is_file() and max(component_by_frame(kept, L.TRACKS_2D, "Boxes2D:class_ids")) >= 1
    rows = (tmp_path / "x.interrupted.txt").read_text().splitlines()
    assert rows and all(len(r.split(",")) == 10 for r in rows) and "\0" not in "".join(rows)
    assert not rec.exists() and not res.exists()
    assert os.listdir(tmp_path)  # and nothing of the second run is there
    assert not [p for p in tmp_path.iterdir() if ".partial." in p.name]


@pytest.mark.parametrize("how", ["command", "python -m"])
def test_reading_a_recording_runs_no_code_from_the_working_folder(tmp_path, how):
    rec = tmp_path / "r.rrd"
    assert runner.invoke(app, ["run", "-t", "sort2d", "-o", str(rec), "--no-images", "--no-depth"]).exit_code == 0
    work = tmp_path / "work"
    work.mkdir()
    marker = tmp_path / "imported"
    for name in ("signal", "typing", "numpy"):  # (the forkserver's reader imported signal; -m's path typing, numpy)
        (work / f"{name}.py").write_text(f"open({str(marker)!r}, 'a').write({name!r})\n")
    script = Path(sys.executable).parent / "sort3d-viz"  # as a user runs it, or through -m, which puts the folder first
    cmd = [str(script)] if how == "command" else [sys.executable, "-m", "sort3d_viz"]
    r = subprocess.run(cmd + ["events", str(rec), "--kind", "id_switch"], cwd=work, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "id switch" in r.stdout
    assert not marker.exists(), marker.read_text()


def test_a_write_error_that_is_not_a_full_disk_ends_the_run_in_one_line(tmp_path):
    """``ulimit -f``: Rerun's writer fails with EFBIG and only logs it; the run must still end, and keep what it wrote."""
    import resource

    limit = 1_000_000
    script = Path(sys.executable).parent / "sort3d-viz"
    r = subprocess.run([str(script), "run", "synthetic:crowd", "-t", "sort2d", "-o", str(tmp_path / "x.rrd")],
                       preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)),
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 2, r.stderr[-2000:]
    ours = [line for line in r.stderr.splitlines() if line.startswith(("error:", "kept"))]
    assert ours[0].startswith(f"error: {tmp_path / 'x.rrd'}: cannot be written") and "x.failed.rrd" in ours[1]
    assert "file size limit (ulimit -f) of 1.0 MB" in ours[0]  # the cause named, not just a stall
    kept = tmp_path / "x.failed.rrd"
    assert 0 < kept.stat().st_size <= limit and not (tmp_path / "x.rrd").exists()
    assert entity_paths(kept)  # readable up to where it stopped


def test_an_output_name_ending_in_a_slash_is_a_folder_even_for_one_sequence(tmp_path):
    r = runner.invoke(app, ["run", "-t", "sort2d", "-o", f"{tmp_path / 'rec'}/", "--results", f"{tmp_path / 'res'}/",
                            "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    assert [p.name for p in (tmp_path / "rec").iterdir()] == ["synthetic-crossing-sort2d.rrd"]
    assert [p.name for p in (tmp_path / "res").iterdir()] == ["synthetic-crossing.txt"]


@pytest.mark.parametrize("row", ["5 0 0 0 0 0 0", "5 1e300 0 0 0 1e300 0", "5 1 0 1e9 0 1 0"])
def test_a_degenerate_image_motion_row_is_refused_naming_its_line(tmp_path, row):
    from sort3d_viz.errors import SequenceError
    from sort3d_viz.sources.calibration import read_image_motion

    gmc = tmp_path / "gmc.txt"
    gmc.write_text("4 1 0 2.5 0 1 -1\n" + row + "\n")
    with pytest.raises(SequenceError, match=r"gmc.txt:2: not a camera's motion"):
        read_image_motion(gmc, 10)
    gmc.write_text("4 1 0 2.5 0 1 -1\n")
    np.testing.assert_allclose(read_image_motion(gmc, 10)[5], [[1, 0, 2.5], [0, 1, -1]])  # a plausible row reads


def test_an_all_zero_kitti_projection_is_refused(tmp_path):
    from sort3d_viz.errors import SequenceError
    from sort3d_viz.sources.kitti import read_calibration

    calib = tmp_path / "0001.txt"
    calib.write_text("P2: " + " ".join(["0"] * 12) + "\n")
    with pytest.raises(SequenceError, match=r"0001.txt:1: P2 is not a camera's projection"):
        read_calibration(calib)


def test_a_frame_with_more_boxes_than_the_limit_is_refused_naming_it(tmp_path):
    from sort3d_viz.pipeline import MAX_DETECTIONS_PER_FRAME

    seq = _sequence(tmp_path / "seq", "many")
    rows = (seq / "det" / "det.txt").read_text()
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 600, size=(MAX_DETECTIONS_PER_FRAME + 1, 2))
    rows += "".join(f"3,-1,{x:.1f},{y:.1f},20,40,0.9,-1,-1,-1\n" for x, y in xy)
    (seq / "det" / "det.txt").write_text(rows)
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code == 2
    assert f"frame 3: {MAX_DETECTIONS_PER_FRAME + 2:,} detections; at most {MAX_DETECTIONS_PER_FRAME:,}" in r.output  # its own row too
    assert (tmp_path / "r.failed.rrd").is_file()  # the frames before it are kept


@pytest.mark.parametrize("key, value", [("seqLength", "1000000000000"), ("imWidth", "1000000"), ("imHeight", "1000000")])
def test_declared_sizes_beyond_the_limits_are_refused_in_one_line(tmp_path, key, value):
    seq = _sequence(tmp_path / "seq", "big")
    ini = seq / "seqinfo.ini"
    ini.write_text("\n".join(f"{key}={value}" if line.startswith(f"{key}=") else line for line in ini.read_text().splitlines()) + "\n")
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code != 0 and len(r.output.strip().splitlines()) == 1
    assert "seqinfo.ini: " in r.output and f"{key}={value}" in r.output  # the value that is off, named
    assert "seqLength 1 to 10,000,000 and the image at most 32768 pixels a side" in r.output


@pytest.mark.parametrize("row, says", [
    ("3.5,-1,100,100,40,100,0.9,-1,-1,-1", "row 6's frame 3.5 is not a frame number"),  # was tracked as frame 3
    ("1000000000,-1,100,100,40,100,0.9,-1,-1,-1", "row 6's frame 1e+09 is not a frame number"),
    ("3,-1,1e308,1e308,1e308,1e308,0.9,-1,-1,-1", "row 6 holds a value beyond 1e+08"),  # x + w overflowed first
    ("3,-1,-1e30,100,1e30,100,0.9,-1,-1,-1", "row 6 holds a value beyond 1e+08"),
])
@pytest.mark.parametrize("where", ["det", "gt"])
def test_a_row_that_is_not_a_frame_or_a_box_is_refused_naming_it(tmp_path, row, says, where):
    seq = _sequence(tmp_path / "seq", "s")
    if where == "gt":
        (seq / "gt").mkdir()
        (seq / "gt" / "gt.txt").write_text((seq / "det" / "det.txt").read_text().replace(",0.9,", ",1,") + row + "\n")
    else:
        with open(seq / "det" / "det.txt", "a") as f:
            f.write(row + "\n")
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()  # one line, no numpy warning before it
    assert len(lines) == 1 and lines[0].startswith(f"error: {seq / where / (where + '.txt')}: ") and says in lines[0], lines
    assert not (tmp_path / "r.rrd").exists()


def test_a_results_lane_with_a_box_past_the_limit_is_refused_naming_its_line(tmp_path):
    seq = _sequence(tmp_path / "seq", "s")
    res = tmp_path / "res.txt"
    res.write_text("1,1,100,100,40,100,1,-1,-1,-1\n2,1,1e300,100,1e300,100,1,-1,-1,-1\n")
    r = runner.invoke(app, ["run", str(seq), "-t", f"results:{res}", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code == 2 and f"{res}:2: a box beyond 1e+08 pixels" in r.output, r.output


@pytest.mark.parametrize("delay", [0.2, 0.6])
def test_ctrl_c_while_the_command_is_still_loading_is_one_line(tmp_path, delay):
    import signal

    script = Path(sys.executable).parent / "sort3d-viz"
    p = subprocess.Popen([str(script), "run", "-t", "sort2d", "--no-images", "-o", str(tmp_path / "r.rrd")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=ctrl_c_reaches)
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and "Traceback" not in err, err[-1500:]


@pytest.mark.parametrize("text, says", [
    ('{"fx": 0, "fy": 0, "cx": 320, "cy": 240}', "camera.json: no width, height, rotation_world_to_camera, centre_world"),
    ("[1, 2, 3]", "camera.json: not a camera (a JSON object"),
    ('{"fx": 0, "fy": 800, "cx": 320, "cy": 240, "width": 640, "height": 480, "rotation_world_to_camera": '
     '[[1,0,0],[0,1,0],[0,0,1]], "centre_world": [0,0,2]}', "fx=0, fy=800, width=640, height=480: focal lengths must be positive"),
    ('{"fx": 800, "fy": 800, "cx": 320, "cy": 240, "width": 640, "height": 480, "rotation_world_to_camera": '
     '[[0,0,0],[0,0,0],[0,0,0]], "centre_world": [0,0,2]}', "rotation_world_to_camera must be a 3x3 rotation"),
])
def test_a_camera_file_that_is_no_camera_is_refused_saying_what_is_off(tmp_path, text, says):
    seq = _sequence(tmp_path / "seq", "s")
    (seq / "camera.json").write_text(text)
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1 and says in r.output, r.output


def test_a_depth_map_of_another_size_is_refused_naming_it(tmp_path):
    seq = _sequence(tmp_path / "seq", "s")
    (seq / "depth").mkdir()
    np.save(seq / "depth" / "000001.npy", np.full((3, 3), 5.0, np.float32))  # placed every box off the map: "no depth"
    r = runner.invoke(app, ["run", str(seq), "-t", "depth", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code == 2 and f"{seq / 'depth' / '000001.npy'}: depth map is 3x3 but seqinfo.ini says 640x480 (frame 1)" in r.output


def test_an_interrupt_inside_a_library_initialisation_is_one_line(monkeypatch, capsys):
    """A Ctrl-C inside a C extension's initialisation surfaces as its ImportError ("initialization failed"): 1 run in
    about 30 printed that traceback; it is the interrupt it was."""
    import builtins
    import signal

    from sort3d_viz import entry

    real = builtins.__import__

    def interrupted_import(name, globals=None, locals=None, fromlist=(), level=0):
        if name == "cli" and level == 1:
            try:
                signal.getsignal(signal.SIGINT)(signal.SIGINT, None)  # the handler main() installed, as the signal would
            except KeyboardInterrupt:
                raise ImportError("initialization failed") from None
        return real(name, globals, locals, fromlist, level)

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT is ignored here (a shell's & started the tests)")
    monkeypatch.setattr(builtins, "__import__", interrupted_import)
    monkeypatch.setattr(entry, "_interrupted", False)
    with pytest.raises(SystemExit) as stop:
        entry.main()
    assert stop.value.code == 130 and capsys.readouterr().err.strip() == "interrupted"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_an_interrupt_an_optional_import_swallowed_still_ends_the_command(monkeypatch, capsys):
    """A Ctrl-C inside an optional library's initialisation surfaces as its ImportError, which the guard around
    the optional import takes for "not installed" and goes on (CI: the run completed with exit 0). It was a Ctrl-C."""
    import builtins
    import signal

    from sort3d_viz import entry

    real = builtins.__import__

    def swallowed(name, globals=None, locals=None, fromlist=(), level=0):
        if name == "cli" and level == 1:
            try:  # what `try: import lap ... except ImportError: lap = None` does with it
                signal.getsignal(signal.SIGINT)(signal.SIGINT, None)
            except KeyboardInterrupt:
                pass
        return real(name, globals, locals, fromlist, level)

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT is ignored here (a shell's & started the tests)")
    monkeypatch.setattr(builtins, "__import__", swallowed)
    monkeypatch.setattr(entry, "_interrupted", False)
    monkeypatch.setattr(sys, "argv", ["sort3d-viz", "trackers"])
    with pytest.raises(SystemExit) as stop:
        entry.main()
    assert stop.value.code == 130 and capsys.readouterr().err.strip() == "interrupted"
