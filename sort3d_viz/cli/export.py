"""``sort3d-viz export``: a lane's camera view of a recording as a video clip, for a bug report or a slide."""

from __future__ import annotations

import functools
from pathlib import Path

import typer

from .common import app, check_writable, fail


@app.command()


def export(
    recording: Path = typer.Argument(..., help="A .rrd written by sort3d-viz run."),
    out: Path = typer.Option(Path("clip.mp4"), "--out", "-o", help="Video to write: .mp4 (mp4v) or .avi (MJPG)."),
    frames: str = typer.Option(None, help="Frames A:B (inclusive; either end may be left out); default the whole run."),
    lane: str = typer.Option(None, help="Which tracker's view, in a comparison recording (default the first)."),
    fps: float = typer.Option(None, min=0.1, help="Frames per second of the clip (default the recording's)."),
) -> None:
    """Render one lane's camera view, with boxes, ids, trails and event markers, into a video (OpenCV; no viewer)."""
    from ..export import ExportError, draw_clip, read_clip
    from ..recording.readback import DamagedRecording, read_isolated

    if not recording.is_file():
        fail(f"{recording}: no such recording")
    if out.suffix.lower() not in (".mp4", ".avi"):
        fail(f"{out}: give a .mp4 or .avi name")
    span = None
    if frames:
        a, sep, b = frames.partition(":")
        try:
            span = (int(a) if a else -(10**9), int(b) if b else (10**9 if sep else int(a)))
        except ValueError:
            fail(f"--frames {frames!r}: expected A:B with whole numbers")
    check_writable(out)
    try:
        data = read_isolated(functools.partial(read_clip, lane=lane, frames=span), recording)
    except DamagedRecording as exc:
        fail(str(exc))
    if isinstance(data, str):
        fail(data)
    try:
        clip = draw_clip(data, out, fps)
    except ExportError as exc:
        fail(str(exc))
    typer.echo(f"{out}: {clip.frames} frames ({clip.first}-{clip.last}) of {data.lane}, {clip.size[0]}x{clip.size[1]} at {clip.fps:g} frames/s")
