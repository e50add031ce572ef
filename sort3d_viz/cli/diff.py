"""``sort3d-viz diff``: the ID switches and fragmentations that appear or disappear between two runs."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import app, fail


@app.command()
def diff(
    a: Path = typer.Argument(..., help="Run A: a .rrd written by sort3d-viz run (with ground truth)."),
    b: Path = typer.Argument(None, help="Run B: another .rrd (default: A again, to compare two of its lanes)."),
    lane_a: str = typer.Option(None, "--lane-a", help="The lane of A to compare (needed when A holds several)."),
    lane_b: str = typer.Option(None, "--lane-b", help="The lane of B (default: the lane of the same name, or B's only lane)."),
    window: int = typer.Option(10, help="Frames either side in which the other run's events for the same person are shown."),
    as_json: bool = typer.Option(False, "--json", help="The changes as one JSON object per line."),
    out: Path = typer.Option(None, "--out", "-o", help="Also write the changes as a layer over B: open both with sort3d-viz view B.rrd OUT.rrd."),
) -> None:
    """List the ID switches and fragmentations only one run has, with both runs' causes."""
    import json

    from ..diff import diff_events
    from ..outputs import OutputError
    from ..recording.readback import DamagedRecording, events_and_lanes, read_isolated, recording_id

    b = b if b is not None else a
    read = {}
    for path in dict.fromkeys([a, b]):
        if not path.is_file():
            fail(f"{path}: no such recording")
        try:
            read[path] = read_isolated(events_and_lanes, path)
        except DamagedRecording as exc:
            fail(str(exc))
        if not read[path][1]:
            fail(f"{path}: holds no tracker lanes (not written by sort3d-viz run?)")
    facts_a, facts_b = read[a][1], read[b][1]
    la = _pick(a, facts_a, lane_a, "--lane-a")
    lb = _pick(b, facts_b, lane_b if lane_b is not None else (la if la in facts_b and (b != a) else None), "--lane-b")
    if a == b and la == lb:
        fail(f"{a}: comparing lane {la} with itself; give --lane-a and --lane-b, or two recordings")
    seq_a, seq_b = facts_a[la].get("sequence"), facts_b[lb].get("sequence")
    if seq_a and seq_b and seq_a != seq_b:  # another scene's events would all read as changes
        fail(f"{a} is a run of {seq_a} and {b} of {seq_b}: a diff compares two runs of one sequence")
    for path, lane, facts in ((a, la, facts_a), (b, lb, facts_b)):
        if not facts[lane].get("frames_with_truth"):
            fail(f"{path}: lane {lane} had no ground truth, so there are no switches to compare")
    rows_a = [r for r in read[a][0] if r.get("tracker") == la]
    rows_b = [r for r in read[b][0] if r.get("tracker") == lb]
    result = diff_events(rows_a, rows_b, f"{a} ({la})", f"{b} ({lb})", window=window)
    if as_json:
        for c in result.changes:
            typer.echo(json.dumps(c.as_dict()))
    else:
        typer.echo(result.table())
        typer.echo("")
        for c in result.changes:
            typer.echo(c.line())
            typer.echo(f"    {c.other_line()}")
    if out is not None:
        from ..recording.diff_layer import write_diff_layer

        try:
            written = write_diff_layer(out, result, recording_id(b), lb if len(facts_b) > 1 else "")
        except OutputError as exc:
            fail(str(exc))
        typer.echo(f"diff layer: {written}; open it over B with: sort3d-viz view {b} {written}", err=True)


def _pick(path: Path, facts: dict, lane: str | None, option: str) -> str:
    """The lane asked for, or the only one."""
    if lane is not None:
        if lane not in facts:
            fail(f"{option} {lane!r}: {path} holds {', '.join(facts)}")
        return lane
    if len(facts) > 1:
        fail(f"{path} holds several lanes ({', '.join(facts)}); choose one with {option}")
    return next(iter(facts))
