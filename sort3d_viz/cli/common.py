"""What every command shares: the typer app, one-line user errors, settings parsing, progress, signals."""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import threading
import time
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NoReturn

import typer

from tracker import TRACKERS

from .. import interrupts
from ..sources.frames import Frame


app = typer.Typer(
    help="Depth-aware SORT tracking with a Rerun debugger: see why identities are lost.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is shown as written: "[[trackers]]" is TOML, not markup
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(asked: bool) -> None:
    if asked:
        from .. import __version__

        typer.echo(f"sort3d-viz {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True, help="Print the version and exit.")) -> None:
    """Depth-aware SORT tracking with a Rerun debugger: see why identities are lost."""


RECORDINGS_DIR = Path("recordings")

#: what a value looks like in --help, by its type (typer writes ``<list[str]>``, ``{RECORDING...}...``)
_METAVARS = {Path: "PATH", int: "N", float: "X", str: "TEXT"}

#: an example or two at the end of each command's --help (the README's "Use" lines)
EXAMPLES = {
    "run": ["sort3d-viz run synthetic:crowd -t sort2d,depth", "sort3d-viz run MOT17/train/MOT17-09-FRCNN --results out.txt"],
    "view": ["sort3d-viz view recordings/synthetic-crossing-depth.rrd", "sort3d-viz view run.rrd --web"],
    "events": ["sort3d-viz events recordings/synthetic-crossing-sort2d+depth.rrd --kind id_switch"],
    "diff": ["sort3d-viz diff a.rrd b.rrd -o d.rrd && sort3d-viz view b.rrd d.rrd"],
    "eval": ["sort3d-viz eval MOT17/train my_results/"],
    "bench": ["sort3d-viz bench synthetic:crossing MOT15/train"],
    "sweep": ["sort3d-viz sweep examples/sweep_mot15.toml --workers 2"],
    "tune": ["sort3d-viz tune MOT17/yolox --check DanceTrack/val -n 30"],
    "export": ["sort3d-viz export run.rrd --lane sort2d --frames 55:75 -o switch.mp4"],
    "synth": ["sort3d-viz synth long-occlusion scenes/long-occlusion"],
    "trackers": ["sort3d-viz trackers"],
}


def readable_help(typer_app: typer.Typer) -> None:
    """Give every argument and option of the app's commands a plain metavar (``PATH``, ``N``, ``TEXT``; an
    argument by its name), unless it names its own, and each command its examples. Called once all are registered."""
    import inspect
    import typing

    for command in typer_app.registered_commands:
        fn = command.callback
        if fn is None:
            continue
        name = command.name or fn.__name__
        if command.epilog is None and name in EXAMPLES:
            command.epilog = "\b\nExamples:\n" + "\n".join(f"  {e}" for e in EXAMPLES[name])  # \b: click keeps the lines as they are
        hints = typing.get_type_hints(fn)
        for name, p in inspect.signature(fn).parameters.items():
            info = p.default
            if not isinstance(info, (typer.models.OptionInfo, typer.models.ArgumentInfo)) or info.metavar is not None:
                continue
            kind = hints.get(name)
            many = typing.get_origin(kind) is list
            base = typing.get_args(kind)[0] if many else kind
            if typing.get_origin(base) is typing.Union:  # Optional[X]
                base = next(a for a in typing.get_args(base) if a is not type(None))
            if base is bool:
                continue
            if isinstance(info, typer.models.ArgumentInfo):
                info.metavar = name.upper()  # typer adds "..." for several
            elif base in _METAVARS:
                info.metavar = _METAVARS[base]


def fail(message: str) -> NoReturn:
    """A user mistake: one line on stderr, exit code 2, no traceback."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def parse_settings(tracker: str, settings: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` pairs typed against the tracker's config fields."""
    if tracker not in TRACKERS:
        fail(f"unknown tracker {tracker!r}; choose from {', '.join(TRACKERS)}")
    fields = {f.name: f for f in dataclasses.fields(TRACKERS[tracker].config)}
    out: dict[str, Any] = {}
    for item in settings:
        name, sep, raw = item.partition("=")
        if not sep or name not in fields:
            fail(f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(fields)}")
        default = getattr(TRACKERS[tracker].config(), name)
        kind = type(default)
        if default is None:  # an optional setting: its annotation says what it holds ("int | None")
            annotation = str(fields[name].type)
            kind = int if annotation.startswith("int") else float if annotation.startswith("float") else str
        try:
            if raw.lower() == "none" and (default is None or "None" in str(fields[name].type)):
                out[name] = None
            elif isinstance(default, bool):
                if raw.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(raw)
                out[name] = raw.lower() in ("true", "1")
            else:
                out[name] = kind(raw)
        except ValueError:
            fail(f"--set {item!r}: {raw!r} is not a valid {kind.__name__}")
    return out


def check_writable(path: Path) -> None:
    """Fail now, in one line, if ``path`` could not be written later; an existing file is left as it is, and
    the probe leaves nothing behind (a run that then fails leaves no empty file)."""
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as exc:
        fail(f"{path}: cannot write here ({exc.strerror or exc})")
    if not existed:
        path.unlink(missing_ok=True)


def progress_bar(label: str, length: int, pace_fps: float | None = None, stop: threading.Event | None = None):
    """Wrap a run's frames in a progress bar (no total for a live stream); ``pace_fps`` plays them at that
    rate (``--realtime``), and once ``stop`` is set no further frame is read (a live run's Ctrl-C)."""

    def wrap(frames: Iterable[Frame]) -> Iterator[Frame]:
        start = time.monotonic()
        with typer.progressbar(frames, length=length or None, label=label, file=sys.stderr) as bar:
            for k, frame in enumerate(bar):
                if pace_fps:
                    time.sleep(max(0.0, start + k / pace_fps - time.monotonic()))
                if stop is not None and stop.is_set():
                    return
                yield frame

    return wrap


@contextlib.contextmanager
def stop_on_signal() -> Iterator[threading.Event]:
    """Ctrl-C (or SIGTERM) sets the event instead of interrupting, so a live run ends after the frame in
    hand with its outputs complete; a second Ctrl-C interrupts as usual. A Ctrl-C the command was started
    ignoring (a shell's ``&``) stays ignored; SIGTERM still ends the run."""
    stop = threading.Event()

    def handler(signum: int, frame: Any) -> None:
        stop.set()
        signal.signal(signal.SIGINT, previous_int)

    previous_int = signal.getsignal(signal.SIGINT)
    if not interrupts.ctrl_c_ignored():
        signal.signal(signal.SIGINT, handler)
    previous_term = signal.signal(signal.SIGTERM, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous_int)
        signal.signal(signal.SIGTERM, previous_term)


def settings_for(names: list[str], settings: list[str]) -> dict[str, dict[str, Any]]:
    """``--set`` values typed per tracker; a setting goes to every tracker that has it."""
    out: dict[str, dict[str, Any]] = {t: {} for t in names}
    ours = [t for t in names if t in TRACKERS]
    for item in settings:
        name = item.partition("=")[0]
        owners = [t for t in ours if name in {f.name for f in dataclasses.fields(TRACKERS[t].config)}]
        if not owners:
            if not ours:
                fail(f"--set {item!r}: the peer trackers run with their own defaults")
            parse_settings(ours[0], [item])  # fails with the list of valid names
        for t in owners:
            out[t].update(parse_settings(t, [item]))
    return out


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM ends a run as Ctrl-C does: the outputs are kept under their interrupted names."""
    previous = signal.signal(signal.SIGTERM, interrupts.on_signal)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
