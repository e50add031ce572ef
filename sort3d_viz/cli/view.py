"""``sort3d-viz view``: open a recording in the native or the web viewer."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import typer

from .common import sigterm_as_interrupt, app, fail


@app.command()


def view(
    recordings: list[Path] = typer.Argument(..., help="A .rrd file written by sort3d-viz run (and layers over it, such as a diff's).", metavar="RECORDING"),
    web: bool = typer.Option(False, "--web", help="Serve the bundled web viewer on localhost instead of opening a window."),
    port: int = typer.Option(0, help="Web viewer port (with --web); 0 picks a free one."),
) -> None:
    """Open a recording in the Rerun viewer, on the frame timeline at its first frame (several files sharing
    a recording id, such as a run and its diff layer, open as one)."""
    from ..recording.framing import readable
    from ..recording.readback import DamagedRecording, lane_facts, read_isolated
    from ..viewer import FileServer, free_port, web_viewer_link

    facts: dict = {}
    for recording in recordings:
        if not recording.is_file():
            fail(f"{recording}: no such recording")
        try:
            facts.update(read_isolated(lane_facts, recording))
        except DamagedRecording as exc:
            fail(str(exc))
    first = min((f.get("first_frame", 1) for f in facts.values()), default=1)
    shown = [readable(r) for r in recordings]
    for r, s in zip(recordings, shown):
        if s != r:
            typer.echo(f"{r} was cut off mid-write (a killed run?); showing its whole messages", err=True)
    # nothing listens beyond this machine; the web viewer fetches the files from this command instead (FileServer)
    cmd = [sys.executable, "-m", "rerun", *([] if web else map(str, shown)), "--bind", "127.0.0.1"]
    if not web and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        fail("no display to open the viewer on: add --web and open the printed link in a browser (ssh -L for a remote machine)")
    if web:
        if port and not _free(port):
            fail(f"--port {port}: something already listens there; give another port, or 0 for a free one")
        web_port, grpc_port = port or free_port(), free_port()
        cmd += ["--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port)]
        files = FileServer(shown)
    else:
        cmd += ["--port", str(free_port())]
    # Its own process group, so that stopping this command stops the viewer binary it starts as well.
    viewer = subprocess.Popen(cmd, stderr=subprocess.DEVNULL if web else None, start_new_session=True)
    code = 0
    try:
        with sigterm_as_interrupt():
            if web:  # the link once the page is served, not before
                if not _wait_listening(web_port, viewer):
                    typer.echo(f"error: the web viewer did not start on port {web_port}", err=True)
                    code = 1
                    raise KeyboardInterrupt
                typer.echo(f"open {web_viewer_link(web_port, files.urls, first)}")
                typer.echo("(add &renderer=webgl to the link if the page stays blank without a GPU; Ctrl-C to stop)")
            code = viewer.wait()
    except KeyboardInterrupt:
        pass
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(viewer.pid, signal.SIGTERM)  # no server left behind
        viewer.wait()
        if web:
            files.close()
    raise typer.Exit(code)


def _free(port: int) -> bool:
    """Whether nothing listens on ``port`` of this machine."""
    with socket.socket() as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _wait_listening(port: int, proc: subprocess.Popen, wait_s: float = 30.0) -> bool:
    """Wait until ``port`` takes connections (False if ``proc`` exits first or it takes too long)."""
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return True
        except OSError:
            time.sleep(0.1)
    return False
