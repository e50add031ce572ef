"""``sort3d-viz synth``: export a synthetic scene as a MOTChallenge sequence."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from ..sources.motchallenge import write_sequence
from ..sources.synthetic import SCENARIOS, SyntheticSource
from .common import app, fail


@app.command()


def synth(
    name: str = typer.Argument(..., help="Scenario: " + ", ".join(SCENARIOS) + "."),
    outdir: Path = typer.Argument(..., help="Folder to write the MOTChallenge sequence into."),
    seed: int = typer.Option(0, min=0, help="Scene seed."),
) -> None:
    """Write a synthetic scenario as a MOTChallenge sequence (seqinfo.ini, img1/, depth/, det/, gt/)."""
    if name not in SCENARIOS:
        fail(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    try:
        outdir.mkdir(parents=True, exist_ok=True)
        (outdir / ".write-test").touch()
        (outdir / ".write-test").unlink()
    except OSError as exc:
        fail(f"{outdir}: cannot write here ({exc.strerror or exc})")
    src = SyntheticSource(name, seed=seed)
    with typer.progressbar(src.frames(), length=src.info.length, label=f"writing {name}", file=sys.stderr) as bar:
        write_sequence(src, outdir, progress=bar)
    typer.echo(f"{outdir}: {src.info.length} frames of {name} (seed {seed}) with exact depth in depth/ (16-bit mm PNG)")
