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
