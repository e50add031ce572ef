"""``sort3d-viz sweep``: a grid of settings, locally or on a Dask cluster."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import USER_ERRORS, SequenceError
from ..sources import open_sources
from .common import check_writable, app, fail


@app.command()


def sweep(
    grid: Path = typer.Argument(..., help="TOML grid: sources = [...] and [[trackers]] tables whose list values are swept."),
    out: Path = typer.Option(Path("sweep"), "--out", "-o", help="Folder for sweep.md, sweep.csv and the results files."),
    workers: int = typer.Option(1, help="Local worker processes."),
    cluster: str = typer.Option(None, help="Address of an existing Dask distributed scheduler (e.g. tcp://10.0.0.5:8786)."),
    record: bool = typer.Option(False, "--record", help="Also write one recording per run, OUT/recordings/<setting>/<sequence>.rrd (a folder the workers share, on a cluster)."),
) -> None:
    """Run sequences x tracker settings, locally or on a Dask cluster, into one metrics table."""
    import time

    from ..bench import write_tables
    from ..sweep import SweepError, load_grid, run_sweep

    if not grid.is_file():
        fail(f"{grid}: no such grid file")
    if workers < 1:
        fail("--workers must be at least 1")
    try:
        g = load_grid(grid)
    except SweepError as exc:
        fail(str(exc))
    check_writable(out / "sweep.md")
    start = time.perf_counter()
    try:
        total = len(g.variants) * sum(len(open_sources(spec)) for spec in g.sources)
    except SequenceError as exc:
        fail(str(exc))
    done = 0

    def progressed(variant: str, seq: str, summary) -> None:
        nonlocal done
        done += 1
        spent = time.perf_counter() - start
        left = spent / done * (total - done)
        typer.echo(f"  [{done}/{total}, about {left:.0f} s left] {seq} / {variant}: {summary.frames} frames", err=True)

    try:
        result = run_sweep(g, out, workers, cluster, on_run=progressed, record=record)
    except (*USER_ERRORS, OSError) as exc:
        fail(str(exc))
    # an interrupted sweep keeps an earlier complete table: its own goes beside it
    md, csv_path = write_tables(result, g.variants, out, "sweep.interrupted" if result.interrupted else "sweep")
    if result.interrupted:  # Ctrl-C: the runs that finished are scored and kept
        typer.echo(f"\ninterrupted after {done} of {total} runs; the tables hold those: {md}, {csv_path}", err=True)
        raise typer.Exit(130)
    typer.echo(md.read_text())
    where = f"cluster {cluster}" if cluster else f"{workers} local process{'es' if workers > 1 else ''}"
    typer.echo(f"{len(g.variants)} settings on {where} in {time.perf_counter() - start:.1f} s; tables: {md}, {csv_path}")
    if record:
        typer.echo(f"recordings: {out / 'recordings'} (one per run)")
    failed = sum(len(v) for v in result.failed.values())
    if failed:
        typer.echo(f"{failed} run(s) failed; they are listed in {md}", err=True)
        raise typer.Exit(1)
