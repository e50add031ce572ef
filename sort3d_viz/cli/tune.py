"""``sort3d-viz tune``: search a tracker's settings with Optuna, then check them on sequences not tuned on."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import typer

from ..errors import USER_ERRORS, SequenceError
from ..sources import open_sources
from .common import app, check_writable, fail


@app.command()


def tune(
    sources: list[str] = typer.Argument(..., help="Sequences to tune on, as for run (each a sequence or a folder of them)."),
    trials: int = typer.Option(30, "--trials", "-n", min=1, help="Trials the study should hold (a resumed study runs the rest)."),
    tracker: str = typer.Option("depth", "--tracker", "-t", help="Tracker whose settings are searched."),
    params: list[str] = typer.Option([], "--param", metavar="NAME=LOW:HIGH[:STEP]", help="A setting to search and its range, repeatable (default: the tracker's usual ones, see tune.SPACES)."),
    objective: str = typer.Option("HOTA", help="TrackEval score to maximise: HOTA, IDF1, MOTA or AssA (mean over groups of sequences)."),
    check: list[str] = typer.Option([], "--check", help="Sequences not tuned on, where the best setting is checked against the defaults (repeatable)."),
    depth: str = typer.Option("auto", help="As for run."),
    detector: str = typer.Option("auto", help="As for run."),
    out: Path = typer.Option(Path("tune"), "--out", "-o", help="Folder for study.db (the resumable study), tune.md and the runs' results."),
    workers: int = typer.Option(1, min=1, help="Local worker processes; this many trials run at once."),
    cluster: str = typer.Option(None, help="Address of an existing Dask distributed scheduler: trials run there, as sweep's do."),
    seed: int = typer.Option(0, min=0, help="Seed of the TPE sampler (same seed, same trials, resumed or not)."),
) -> None:
    """Search a tracker's settings (Optuna TPE, TrackEval's score), resumably; report the best, its importance, and a check."""
    from ..sweep import dask_map, process_map
    from ..tune import Tuner, TuneError, report, search_space

    try:
        space = search_space(tracker, params)
        tune_on = [s for spec in sources for s in open_sources(spec)]
        check_on = [s for spec in check for s in open_sources(spec)]
    except (TuneError, SequenceError) as exc:
        fail(str(exc))
    names = {s.info.name for s in tune_on}
    if overlap := sorted(names & {s.info.name for s in check_on}):
        fail(f"--check {overlap[0]}: also tuned on; check on sequences the tune never saw")
    check_writable(out / "tune.md")
    mapper = dask_map(cluster) if cluster else process_map(workers)
    batch = workers if not cluster else max(workers, 2)
    try:
        tuner = Tuner(tune_on, tracker, space, out, objective, depth, detector, seed, mapper, batch)
    except TuneError as exc:
        fail(str(exc))
    done = tuner.completed()
    if done:
        typer.echo(f"resuming {out / 'study.db'}: {done} trial(s) done", err=True)
    from tqdm import tqdm

    bar = tqdm(total=trials, initial=min(done, trials), desc=f"tune {tracker} ({objective})", file=sys.stderr, unit="trial")

    def progressed(n: int, value: float | None, best: float) -> None:
        bar.update(max(0, min(n, trials) - bar.n))
        bar.set_postfix_str(f"last {value:.2f}, best {best:.2f}" if value is not None and not math.isnan(best) else "last failed")

    try:
        tuner.run(trials, progressed)
        bar.close()
        result = tuner.result(check_on)
    except (*USER_ERRORS, OSError) as exc:
        bar.close()
        fail(str(exc))
    text, warnings = report(result, tracker, objective, depth)
    (out / "tune.md").write_text(text + "\n" + "".join(w + "\n" for w in warnings))
    typer.echo(text)
    for w in warnings:
        typer.echo(w, err=True)
    typer.echo(f"study: {out / 'study.db'} (run again to add trials); report: {out / 'tune.md'}")
