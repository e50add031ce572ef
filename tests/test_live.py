"""Live runs: streaming to a viewer while tracking, and cameras or streams as sources that Ctrl-C ends cleanly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from rerun.chunk import RrdReader
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.recording.readback import component_rows
from sort3d_viz.sources import open_sources
from sort3d_viz.sources.synthetic import SyntheticSource

from .conftest import ctrl_c_reaches, free_port

runner = CliRunner()
_TIMELINES = ("frame", "time", "log_time", "log_tick")


def _contents(path: Path) -> dict[tuple[str, str], list]:
    """Every component row of a recording by entity and component, with its frame (the start time left out)."""
    out: dict[tuple[str, str], list] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        frames = batch.column("frame").to_pylist() if "frame" in batch.schema.names else [-1] * batch.num_rows
        for name in batch.schema.names:
            if ":" not in name or name in _TIMELINES or name == "RecordingInfo:start_time":
                continue
            for f, v in zip(frames, batch.column(name).to_pylist()):
                if v is not None:
                    out.setdefault((chunk.entity_path, name), []).append((f, repr(v)))
    return {k: sorted(v) for k, v in out.items()}


def test_connect_streams_to_a_headless_viewer_while_tracking_and_writes_the_same_file(tmp_path, headless_viewer):
    viewer, url = headless_viewer.client, headless_viewer.url
    live = tmp_path / "live.rrd"
    run = subprocess.Popen([sys.executable, "-m", "sort3d_viz.cli", "run", "synthetic:crossing", "--connect", url, "--realtime", "-o", str(live)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen_while_running = []
    while run.poll() is None:
        state = viewer.get_state()
        if run.poll() is None and state.recordings:
            frame = next((t for t in state.recordings[0].timelines if t.name == "frame"), None)
            if frame is not None:
                seen_while_running.append(frame.end)
        time.sleep(0.5)
    out, err = run.communicate()
    assert run.returncode == 0, err
    # Frames arrived in the viewer while the run was still going, more of them each time.
    partial = sorted({f for f in seen_while_running if f < 90})  # the run writes its last frames as it finishes
    assert len(partial) >= 3 and seen_while_running == sorted(seen_while_running), seen_while_running
    paths = {e.entity_path for e in viewer.get_recording_schema(paths_only=True).entities}
    assert {"/world/camera/image/tracks", "/association/cost", "/events"} <= paths
    plain = tmp_path / "plain.rrd"
    r = runner.invoke(app, ["run", "synthetic:crossing", "-o", str(plain)])
    assert r.exit_code == 0, r.output
    assert _contents(live) == _contents(plain)  # the same recording, whether streamed or not
    # ... and about the same size: the streamed frames' small chunks are merged when the run ends (they made it 2.7x)
    assert live.stat().st_size < 1.1 * plain.stat().st_size, (live.stat().st_size, plain.stat().st_size)


def test_connect_to_nothing_is_one_line(tmp_path):
    r = runner.invoke(app, ["run", "synthetic:crossing", "--connect", f"rerun+http://127.0.0.1:{free_port()}/proxy", "-o", str(tmp_path / "x.rrd")])
    assert r.exit_code == 2 and "no viewer answers there" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["run", "synthetic:crossing", "--connect", "localhost", "-o", str(tmp_path / "x.rrd")])
    assert r.exit_code == 2 and "expected a viewer URL" in r.output
    assert not (tmp_path / "x.rrd").exists()


def _video(path: Path, pets: Path | None, frames: int = 60) -> tuple[Path, bool]:
    """An MP4 of real footage (PETS09's first frames, where ../shared has them) or of the synthetic crossing:
    what a camera gives, frames and nothing else. Also says whether it is real (the detector finds people there)."""
    images = [cv2.imread(str(p)) for p in sorted(pets.glob("*.jpg"))[:frames]] if pets is not None else []
    real = bool(images)
    if not real:
        images = [cv2.cvtColor(f.image, cv2.COLOR_RGB2BGR) for _, f in zip(range(frames), SyntheticSource("crossing").frames())]
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (w, h))
    for image in images:
        writer.write(image)
    writer.release()
    return path, real


def test_a_stream_runs_until_ctrl_c_and_its_recording_is_complete(tmp_path, shared_if_present):
    video, real = _video(tmp_path / "cam.mp4", shared_if_present("data", "MOT15", "train", "PETS09-S2L1", "img1"))
    url = video.resolve().as_uri()  # file:///…/cam.mp4: opened as a stream, with no length known up front
    (source,) = open_sources(url)
    assert source.offers.live and source.info.length == 0 and source.info.width > 0
    out = tmp_path / "cam.rrd"
    run = subprocess.Popen([sys.executable, "-m", "sort3d_viz.cli", "run", url, "-t", "sort2d", "--realtime", "-o", str(out), "--results", str(tmp_path / "cam.txt")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=ctrl_c_reaches)

    def rows_written() -> int | None:  # None until the run tracks its first frame and its results file appears
        partial = list(tmp_path.glob("cam.partial.*.txt"))
        return partial[0].read_text().count("\n") if partial else None

    deadline = time.monotonic() + 60
    while rows_written() is None and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # a few frames at the stream's rate; with PETS09's walkers, until some rows are in
    while real and (rows_written() or 0) <= 20 and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 0, err
    assert out.is_file() and not list(tmp_path.glob("*.interrupted.*")) and not list(tmp_path.glob("*.partial.*"))
    frames = {f for f, _ in component_rows(out, "stats/detections", "Scalars:scalars")}
    assert 0 < len(frames) < 60 and frames == set(range(1, max(frames) + 1)), sorted(frames)
    rows = np.loadtxt(tmp_path / "cam.txt", delimiter=",", ndmin=2) if (tmp_path / "cam.txt").stat().st_size else np.empty((0, 10))
    assert not len(rows) or rows[:, 0].max() <= max(frames)  # whole rows of the frames tracked, nothing after
    if real:  # the shipped detector finds PETS09's walkers: the stream was tracked, not just read
        assert len(rows) > 20


def test_a_camera_that_is_not_there_is_one_line(tmp_path):
    r = runner.invoke(app, ["run", "webcam:7", "-o", str(tmp_path / "x.rrd")])
    assert r.exit_code == 2 and "webcam:7" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["run", "webcam:front", "-o", str(tmp_path / "x.rrd")])
    assert r.exit_code == 2 and "webcam:N" in r.output


def test_live_without_a_display_is_one_line_at_once(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    start = time.monotonic()
    r = runner.invoke(app, ["run", "--live", "-o", str(tmp_path / "x.rrd")])
    assert r.exit_code == 2 and "--live: no display to open a viewer on" in r.output and "--connect" in r.output, r.output
    assert time.monotonic() - start < 10 and not (tmp_path / "x.rrd").exists()


def test_live_whose_viewer_cannot_start_says_why(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":97")  # no X server there: the real viewer process exits
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = runner.invoke(app, ["run", "--live", "-o", str(tmp_path / "x.rrd")])
    assert r.exit_code == 2 and "--live: the viewer exited before it could be streamed to" in r.output, r.output


def _kill_group(pgid: int) -> None:
    """Kill every process of the group ``pgid`` (none left: nothing to do)."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def test_a_viewer_that_goes_away_mid_run_leaves_the_file_complete(tmp_path):
    """A real gRPC server (Rerun's own, no GPU needed) killed while the run streams to it: the run finishes its file."""
    port = free_port()
    # ``python -m rerun`` runs the server as a child binary: in a session of its own, the whole group is killed
    # (killing the wrapper alone left one server running after every test run)
    server = subprocess.Popen([sys.executable, "-m", "rerun", "--serve-grpc", "--port", str(port)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                __import__("socket").create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.2)
        out = tmp_path / "live.rrd"
        run = subprocess.Popen([sys.executable, "-m", "sort3d_viz", "run", "synthetic:crowd", "-t", "sort2d",
                                "--connect", f"rerun+http://127.0.0.1:{port}/proxy", "-o", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
        while not list(tmp_path.glob("live.partial.*")) and run.poll() is None:
            time.sleep(0.1)
        time.sleep(0.5)
        assert run.poll() is None
        _kill_group(server.pid)  # the viewer goes away mid-run
        stdout, stderr = run.communicate(timeout=300)
    finally:
        _kill_group(server.pid)
        server.wait()
    assert run.returncode == 0 and "cannot be written" not in stderr, stderr  # (when Rerun notices, one note says so)
    assert "went away" not in stderr or f"{out} is still written" in stderr
    plain = tmp_path / "plain.rrd"
    assert runner.invoke(app, ["run", "synthetic:crowd", "-t", "sort2d", "-o", str(plain)]).exit_code == 0
    events = lambda p: runner.invoke(app, ["events", str(p), "--json"]).output  # noqa: E731
    assert events(out) == events(plain) and events(out).count("{") > 50  # every frame's events are in the file


def test_a_camera_that_is_not_there_prints_our_line_alone(tmp_path):
    """OpenCV's own log (a dozen lines from the backends it probes) stays quiet; our line says it all."""
    r = subprocess.run([sys.executable, "-m", "sort3d_viz", "run", "webcam:7", "-o", str(tmp_path / "x.rrd")],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    lines = [x for x in (r.stdout + r.stderr).splitlines() if x.strip()]
    assert r.returncode == 2 and lines == ["error: webcam:7: OpenCV cannot open this camera or stream"], lines


def test_a_live_run_started_with_ctrl_c_ignored_keeps_ignoring_it_and_ends_on_sigterm():
    """A live run turns Ctrl-C into "stop after this frame"; where the command was started ignoring Ctrl-C (a
    shell's ``&``) it stays ignored, as everywhere else in the command, and SIGTERM still stops the run."""
    from sort3d_viz.cli.common import stop_on_signal

    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with stop_on_signal() as stop:
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGTERM)
            deadline = time.monotonic() + 5
            while not stop.is_set() and time.monotonic() < deadline:
                time.sleep(0.01)
            assert stop.is_set()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
