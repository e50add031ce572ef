"""``sort3d-viz bench``: score trackers with TrackEval into tables and a radar chart."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import USER_ERRORS, SequenceError
from ..peers import PEERS
from ..runner import lane_names
from ..sources import open_sources
from ..sources.synthetic import SCENARIOS
from .common import check_writable, app, fail


@app.command()


def bench(
    sources: list[str] = typer.Argument(None, help="Sources as for run (default: the synthetic scenarios)."),
    trackers: str = typer.Option("sort2d,iou3d,euclid3d,depth", help="Comma-separated trackers."),
    out: Path = typer.Option(Path("bench"), "--out", "-o", help="Folder for bench.md, bench.csv, radar.png and the results files."),
    detector: str = typer.Option("auto", help="As for run."),
    ablation: bool = typer.Option(True, help="Also run each depth-aware tracker with --depth none (its 2D twin)."),
    peers: bool = typer.Option(True, help="Also run roboflow's SORT, ByteTrack, OC-SORT and BoT-SORT when the [peers] extra is installed."),
    seed: int = typer.Option(0, min=0, help="Seed of synthetic scenarios."),
) -> None:
    """Score trackers on sequences with TrackEval: one table (Markdown, CSV) and a radar chart."""
    from ..bench import radar_chart, run_bench, variants_with_ablation, write_tables
    from ..peers import available

    names = [t.strip() for t in trackers.split(",") if t.strip()]
    for t in names:
        if t not in lane_names():
            fail(f"unknown tracker {t!r}; choose from {', '.join(lane_names())}")
    if peers and available():
        names += [p for p in PEERS if p not in names]
    specs = sources or [f"synthetic:{name}" for name in SCENARIOS]
    try:
        srcs = [s for spec in specs for s in open_sources(spec, seed=seed)]
    except SequenceError as exc:
        fail(str(exc))
    check_writable(out / "bench.md")
    variants = variants_with_ablation(names, ablation)
    typer.echo(f"{len(srcs)} sequences x {len(variants)} trackers", err=True)
    try:
        result = run_bench(srcs, variants, out, detector, on_run=lambda v, s, r: typer.echo(f"  {s} / {v}: {r.frames} frames", err=True),
                           keep_on_interrupt=True)
    except USER_ERRORS as exc:
        fail(str(exc))
    part = ".interrupted" if result.interrupted else ""  # an interrupted bench keeps an earlier complete table
    md, csv_path = write_tables(result, variants, out, f"bench{part}")
    png = radar_chart(result, variants, out / f"radar{part}.png")
    if result.interrupted:  # Ctrl-C: the runs that finished are scored and kept
        runs = sum(len(v) for v in result.timings.values())
        typer.echo(f"\ninterrupted after {runs} of {len(srcs) * len(variants)} runs; the tables hold those: {md}, {csv_path}", err=True)
        raise typer.Exit(130)
    typer.echo(md.read_text())
    typer.echo(f"tables: {md}, {csv_path}; chart: {png}")
