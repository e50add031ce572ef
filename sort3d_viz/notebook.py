"""``sort3d_viz.show(REC)``: a recording opened inline in Jupyter, in Rerun's own notebook viewer (the ``[notebook]`` extra)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def show(recording: str | Path, width: int | str = "auto", height: int | str = 720) -> Any:
    """Open ``recording`` (a ``.rrd`` from ``sort3d-viz run``) in a viewer widget; returns it (the cell displays it).

    The file is sent whole to the viewer with its blueprint, as ``sort3d-viz view`` opens it.
    """
    path = Path(recording)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording")
    try:
        from rerun_notebook import Viewer
    except ImportError:
        raise ImportError("sort3d_viz.show needs Rerun's notebook viewer: pip install 'sort3d-viz[notebook]'") from None
    viewer = Viewer(width=width, height=height)
    viewer.send_rrd(path.read_bytes())  # held until the widget is drawn, then streamed to it
    return viewer
