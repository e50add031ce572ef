"""Viewers: free ports, the web viewer's link that opens the recording itself, and live viewers to stream to."""

from __future__ import annotations

import socket
from urllib.parse import quote, urlparse


def free_port() -> int:
    """A TCP port on localhost that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def web_viewer_link(web_port: int, grpc_port: int, first_frame: int = 1) -> str:
    """The page that loads the recording served on ``grpc_port``, on the ``frame`` timeline at ``first_frame``.

    The bare web-viewer address opens Rerun's welcome page; the recording comes only through the
    ``url`` parameter naming the gRPC proxy, and ``#when=`` sets the time cursor.
    """
    source = f"{proxy_url(grpc_port)}#when=frame@{first_frame}"
    return f"http://127.0.0.1:{web_port}/?url={quote(source, safe='')}"


def proxy_url(port: int) -> str:
    """The gRPC address a viewer on ``port`` takes data at."""
    return f"rerun+http://127.0.0.1:{port}/proxy"


def spawn_viewer() -> str:
    """Start a native viewer on a free port (it stays open after the run) and return its URL."""
    import rerun as rr

    port = free_port()
    rr.spawn(port=port, connect=False, hide_welcome_screen=True)
    return proxy_url(port)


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
