"""Serving a recording to the web viewer: free ports and the link that opens the recording itself."""

from __future__ import annotations

import socket
from urllib.parse import quote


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
    source = f"rerun+http://127.0.0.1:{grpc_port}/proxy#when=frame@{first_frame}"
    return f"http://127.0.0.1:{web_port}/?url={quote(source, safe='')}"
