"""Viewers: free ports, the web viewer's link that opens the recording itself, and live viewers to stream to."""

from __future__ import annotations

import http.server
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from urllib.parse import quote, urlparse


def free_port() -> int:
    """A TCP port on localhost that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def web_viewer_link(web_port: int, files: list[str], first_frame: int = 1) -> str:
    """The page that loads the recordings at the ``files`` addresses, on the ``frame`` timeline at ``first_frame``.

    The bare web-viewer address opens Rerun's welcome page; each recording comes through a ``url``
    parameter, and ``#when=`` sets the time cursor. The files are fetched over HTTP and read in their own
    order (blueprint, then frame 1 onwards). Through rerun's gRPC proxy a cursor asked for at frame 1 now and
    then landed on frame 6 or 11, the first frame of a later chunk (most likely the server's replay order).
    """
    return f"http://127.0.0.1:{web_port}/?" + "&".join(f"url={quote(f'{f}#when=frame@{first_frame}', safe='')}" for f in files)


class FileServer:
    """The given files over HTTP on localhost (``/0.rrd``, ``/1.rrd``, ...), readable by a page on another port."""

    def __init__(self, paths: list[Path], port: int = 0) -> None:
        served = {f"/{k}.rrd": Path(p) for k, p in enumerate(paths)}

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802  (the name http.server calls)
                path = served.get(self.path.split("?", 1)[0])
                if path is None:
                    self.send_error(404)
                    return
                with path.open("rb") as f:
                    self.send_response(200)
                    self.send_header("Content-Type", "application/octet-stream")
                    self.send_header("Content-Length", str(os.fstat(f.fileno()).st_size))
                    self.send_header("Access-Control-Allow-Origin", "*")  # the viewer's page is on another port
                    self.end_headers()
                    shutil.copyfileobj(f, self.wfile)

            def log_message(self, *args: object) -> None:  # quiet: the command prints only the link
                pass

        self._server = http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.urls = [f"http://127.0.0.1:{self._server.server_address[1]}{name}" for name in served]
        threading.Thread(target=self._server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()


def proxy_url(port: int) -> str:
    """The gRPC address a viewer on ``port`` takes data at."""
    return f"rerun+http://127.0.0.1:{port}/proxy"


class ViewerError(RuntimeError):
    """A viewer that cannot be started here (no display, or it exited): the message says what to do instead."""


#: how long a spawned viewer may take to listen, and how long it must then stay up (its window opened)
SPAWN_WAIT_S = 20.0
SETTLE_S = 3.0
_NO_DISPLAY = ("no display to open a viewer on; start one where you can see it (`rerun --port 9876`, or "
               "`rerun --serve-web` for a browser) and pass --connect rerun+http://HOST:9876/proxy")


def spawn_viewer() -> str:
    """Start a native viewer on a free port (it stays open after the run) and return its URL once it listens.

    The viewer is its own process (``python -m rerun``), as ``rerun`` on the command line would start it;
    without a display, or if it exits before it listens, ``ViewerError`` says why in one line.
    """
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError(_NO_DISPLAY)
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "rerun", "--port", str(port), "--hide-welcome-screen", "--expect-data-soon"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + SPAWN_WAIT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            last = (proc.stderr.read().decode(errors="replace").strip().splitlines() or ["no message"])[-1] if proc.stderr else ""
            raise ViewerError(f"the viewer exited before it could be streamed to ({last[-160:]}); {_NO_DISPLAY.split('; ', 1)[1]}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        except OSError:
            time.sleep(0.2)
            continue
        # It listens before it opens its window, and a viewer that cannot open one exits then: wait for that.
        try:
            proc.wait(timeout=SETTLE_S)
        except subprocess.TimeoutExpired:
            if proc.stderr is not None:
                proc.stderr.close()  # it runs on after the run: its messages are its own
            return proxy_url(port)
    proc.kill()
    raise ViewerError(f"the viewer did not listen within {SPAWN_WAIT_S:.0f} s; {_NO_DISPLAY.split('; ', 1)[1]}")


def viewer_problem(url: str) -> str | None:
    """Why nothing can be streamed to ``url`` (not a viewer URL, or nothing answers there), or None."""
    parsed = urlparse(url)
    if not parsed.scheme.startswith("rerun") or not parsed.hostname or not parsed.port:
        return "expected a viewer URL such as rerun+http://127.0.0.1:9876/proxy"
    try:
        socket.create_connection((parsed.hostname, parsed.port), timeout=3).close()
    except OSError as exc:
        return f"no viewer answers there ({exc.strerror or exc})"
    return None
