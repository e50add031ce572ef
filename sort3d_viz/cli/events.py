"""``sort3d-viz events``: list the events a recording holds."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import app, fail


@app.command()


def events(
    recording: Path = typer.Argument(..., help="A .rrd written by sort3d-viz run on a sequence with ground truth."),
    kind: list[str] = typer.Option([], "--kind", "-k", help="Only these kinds: id_switch, fragmentation, lost, recovered, occlusion (repeatable)."),
    track: int = typer.Option(None, help="Only events involving this track id (new or old)."),
    gt: int = typer.Option(None, help="Only events of this ground-truth person."),
    frames: str = typer.Option(None, help="Only frames A:B (inclusive; either end may be left out)."),
    tracker: str = typer.Option(None, help="Only this tracker's events (comparison recordings)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object per line instead of text."),
) -> None:
    """List the events stored in a recording, with frames and causes, without opening the viewer."""
    import json

    from ..events import EVENT_KINDS, Event
    from ..recording.readback import DamagedRecording, events_and_lanes, read_isolated

    if not recording.is_file():
        fail(f"{recording}: no such recording")
    bad = [k for k in kind if k not in EVENT_KINDS]
    if bad:
        fail(f"--kind {bad[0]!r}: choose from {', '.join(EVENT_KINDS)}")
    lo, hi = -(10**9), 10**9
    if frames:
        a, sep, b = frames.partition(":")
        try:
            lo = int(a) if a else lo
            hi = int(b) if b else (hi if sep else lo)
        except ValueError:
            fail(f"--frames {frames!r}: expected A:B with whole numbers")
    try:
        rows, facts = read_isolated(events_and_lanes, recording)
    except DamagedRecording as exc:
        fail(str(exc))
    if not facts:
        fail(f"{recording}: holds no tracker lanes (not written by sort3d-viz run?)")
    if tracker is not None and tracker not in facts:
        fail(f"--tracker {tracker!r}: {recording} holds {', '.join(facts)}")
    lanes = [tracker] if tracker is not None else list(facts)
    if not any(facts[t].get("frames_with_truth") for t in lanes):
        fail(f"{recording}: the run had no ground truth, so there are no events to list (events need gt/gt.txt or a synthetic scene)")
    rows = [
        r for r in rows
        if (not kind or r["kind"] in kind) and lo <= r["frame"] <= hi
        and (track is None or track in (r.get("track"), r.get("old_track")))
        and (gt is None or r.get("gt_id") == gt) and (tracker is None or r.get("tracker") == tracker)
    ]
    for r in rows:
        if as_json:
            typer.echo(json.dumps(r))
            continue
        event = Event.from_row(r)
        lane = f"[{r['tracker']}] " if r.get("tracker") else ""
        typer.echo(lane + event.line())  # the same line as the recording's WARN log
    if not as_json:
        typer.echo(f"{len(rows)} events", err=True)
