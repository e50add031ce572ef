"""``sort3d-viz trackers``: every tracker and what each setting means."""

from __future__ import annotations

import dataclasses

import typer

from tracker import TRACKERS, make_config

from .common import app


@app.command("trackers")


def list_trackers() -> None:
    """List the trackers and their settings: default, and what each one means (units included)."""
    import textwrap

    from ..config_docs import field_docs

    for name, spec in TRACKERS.items():
        config_cls, desc = spec.config, spec.description
        typer.echo(f"{name}: {desc}")
        docs = field_docs(config_cls)
        for f in dataclasses.fields(config_cls):
            typer.echo(f"    {f.name} = {getattr(make_config(name), f.name)!r}")
            if f.name in docs:
                typer.echo(textwrap.fill(docs[f.name], width=100, initial_indent=" " * 8, subsequent_indent=" " * 8))
    from ..peers import PEER_ALIASES, PEERS, available

    aliases = {v: k for k, v in PEER_ALIASES.items()}
    typer.echo("")
    typer.echo("Peers (roboflow trackers, the [peers] extra" + ("" if available() else ", not installed here") + "), with their own defaults:")
    for name, cls in PEERS.items():
        typer.echo(f"    {name}" + (f" (or {aliases[name]})" if name in aliases else "") + f": {cls}")
    typer.echo("results:PATH: any tracker's results file (MOTChallenge or KITTI rows), or a folder of them, replayed as a lane.")
