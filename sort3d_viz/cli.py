"""The ``sort3d-viz`` command line: run a tracker into a recording, view it, export scenes."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NoReturn

import typer

from tracker import DEFAULT_TRACKER, TRACKERS, make_config

from .depth import DepthError
from .descriptors import DescriptorConfig
from .detectors import DetectorError
from .frames import Frame
from .motchallenge import SequenceError, write_sequence
from .pipeline import DetectionError, ResultsWriter, run_tracker
from .recording import RecordingOptions, RecordingSink
from .runner import PlanError, plan
from .sources import DEFAULT_SOURCE, open_sources, source_slug
from .synthetic import SCENARIOS, SyntheticSource

app = typer.Typer(
    help="Depth-aware SORT tracking with a Rerun debugger: see why identities are lost.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

RECORDINGS_DIR = Path("recordings")


def fail(message: str) -> NoReturn:
    """A user mistake: one line on stderr, exit code 2, no traceback."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def _parse_settings(tracker: str, settings: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` pairs typed against the tracker's config fields."""
    if tracker not in TRACKERS:
        fail(f"unknown tracker {tracker!r}; choose from {', '.join(TRACKERS)}")
    fields = {f.name: f for f in dataclasses.fields(TRACKERS[tracker][0])}
    out: dict[str, Any] = {}
    for item in settings:
        name, sep, raw = item.partition("=")
        if not sep or name not in fields:
            fail(f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(fields)}")
        default = getattr(TRACKERS[tracker][0](), name)
        try:
            if isinstance(default, bool):
                if raw.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(raw)
                out[name] = raw.lower() in ("true", "1")
            else:
                out[name] = type(default)(raw)
        except ValueError:
            fail(f"--set {item!r}: {raw!r} is not a valid {type(default).__name__}")
    return out


def _check_writable(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as exc:
        fail(f"{path}: cannot write here ({exc.strerror or exc})")


def _progress(label: str, length: int):
    def wrap(frames: Iterable[Frame]) -> Iterator[Frame]:
        with typer.progressbar(frames, length=length, label=label, file=sys.stderr) as bar:
            yield from bar

    return wrap


@app.command()
def run(
    source: str = typer.Argument(DEFAULT_SOURCE, help="synthetic:NAME (" + ", ".join(SCENARIOS) + "), a MOTChallenge sequence or folder of them, a KITTI training root or sequence file, a video, or a folder of images."),
    tracker: str = typer.Option(DEFAULT_TRACKER, "--tracker", "-t", help="Tracker: " + "; ".join(f"{k} = {v[2]}" for k, v in TRACKERS.items()) + "."),
    detector: str = typer.Option("auto", help="public (the sequence's own detections), nanodet (shipped), or PATH.onnx (a YOLOv8 export); auto picks public when there are detections."),
    depth: str = typer.Option("auto", help="gt, sensor (depth/ images), geometry (ground plane), detections (KITTI 3D), model:PATH.onnx, or none (2D twins); auto picks the best available."),
    out: Path = typer.Option(None, "--out", "-o", help="Recording to write (default recordings/<source>-<tracker>.rrd); a folder when SOURCE holds several sequences."),
    results: Path = typer.Option(None, "--results", help="Also write tracks (MOTChallenge rows, KITTI rows for KITTI); a folder when SOURCE holds several sequences."),
    settings: list[str] = typer.Option([], "--set", help="Tracker setting NAME=VALUE, repeatable (e.g. --set max_age=20)."),
    seed: int = typer.Option(0, help="Seed of a synthetic scenario (same seed, same scene)."),
    min_score: float = typer.Option(None, help="Drop detections scoring below this (public detections), or the detector's score threshold."),
    depth_statistic: str = typer.Option("robust", help="Depth range inside a box from a depth map: robust (central-region percentiles) or minmax (the seed's)."),
    no_images: bool = typer.Option(False, "--no-images", help="Leave video frames out of the recording."),
    no_depth: bool = typer.Option(False, "--no-depth", help="Leave depth maps out of the recording."),
    confidence: float = typer.Option(0.95, help="Probability inside the drawn covariance ellipsoids."),
) -> None:
    """Track SOURCE and write a Rerun recording of every association decision."""
    overrides = _parse_settings(tracker, settings)
    if depth_statistic not in ("robust", "minmax"):
        fail(f"--depth-statistic {depth_statistic!r}: choose robust or minmax")
    if not 0.0 < confidence < 1.0:
        fail("--confidence must lie strictly between 0 and 1")
    try:
        sources = open_sources(source, seed=seed, min_score=min_score if min_score is not None else float("-inf"))
    except SequenceError as exc:
        fail(str(exc))
    many = len(sources) > 1
    options = RecordingOptions(confidence=confidence, log_images=not no_images, log_depth=not no_depth)
    for src in sources:
        try:
            p = plan(src, tracker, overrides, detector, depth, min_score, DescriptorConfig(statistic=depth_statistic))  # type: ignore[arg-type]
        except (PlanError, SequenceError, DetectorError, DepthError, ValueError) as exc:
            fail(str(exc))
        slug = source_slug(src)
        rec_path = (out / f"{slug}-{tracker}.rrd" if many else out) if out is not None else RECORDINGS_DIR / f"{slug}-{tracker}.rrd"
        _check_writable(rec_path)
        sinks: list[Any] = [RecordingSink(rec_path, src.info, tracker, options)]
        res_path = None
        if results is not None:
            res_path = results / f"{src.info.name if p.results_format == 'mot' else getattr(src, 'seq', slug)}.txt" if many else results
            _check_writable(res_path)
            sinks.append(ResultsWriter(res_path, p.results_format))
        try:
            summary = run_tracker(src, p.tracker, sinks, p.depth, p.detector, progress=_progress(f"{src.info.name} / {tracker}", src.info.length))
        except (SequenceError, DetectorError, DepthError, DetectionError, ValueError) as exc:
            typer.echo(f"error: {exc}", err=True)
            typer.echo(f"the recording {rec_path} holds the frames tracked before the error", err=True)
            raise typer.Exit(2)
        except KeyboardInterrupt:
            typer.echo(f"\ninterrupted; {rec_path} holds the frames tracked so far", err=True)
            raise typer.Exit(130)
        line = f"{src.info.name} / {tracker} ({p.detector_name} detections, {p.depth.name} depth): {summary.frames} frames, {summary.tracks} tracks"
        if summary.id_switches is not None:
            line += f", {summary.id_switches} ID switches against ground truth"
        typer.echo(line)
        typer.echo(f"recording: {rec_path} ({rec_path.stat().st_size / 1e6:.1f} MB); open it with: sort3d-viz view {rec_path}")
        if res_path is not None:
            typer.echo(f"results: {res_path}")


@app.command()
def view(
    recording: Path = typer.Argument(..., help="A .rrd file written by sort3d-viz run."),
    web: bool = typer.Option(False, "--web", help="Serve the bundled web viewer on localhost instead of opening a window."),
    port: int = typer.Option(9090, help="Web viewer port (with --web)."),
) -> None:
    """Open a recording in the Rerun viewer."""
    if not recording.is_file():
        fail(f"{recording}: no such recording")
    try:
        from rerun.chunk import RrdReader

        RrdReader(recording).recordings()
    except Exception as exc:  # the reader raises various errors for non-rrd files
        fail(f"{recording}: not a readable Rerun recording ({exc})")
    cmd = [sys.executable, "-m", "rerun", str(recording)]
    if web:
        cmd += ["--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(port)]
        typer.echo(f"serving the web viewer on http://127.0.0.1:{port} (Ctrl-C to stop)")
    raise typer.Exit(subprocess.call(cmd))


@app.command()
def synth(
    name: str = typer.Argument(..., help="Scenario: " + ", ".join(SCENARIOS) + "."),
    outdir: Path = typer.Argument(..., help="Folder to write the MOTChallenge sequence into."),
    seed: int = typer.Option(0, help="Scene seed."),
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


@app.command()
def bench(
    sources: list[str] = typer.Argument(None, help="Sources as for run (default: the synthetic scenarios)."),
    trackers: str = typer.Option("sort2d,iou3d,euclid3d,depth", help="Comma-separated trackers."),
    out: Path = typer.Option(Path("bench"), "--out", "-o", help="Folder for bench.md, bench.csv, radar.png and the results files."),
    detector: str = typer.Option("auto", help="As for run."),
    ablation: bool = typer.Option(True, help="Also run each depth-aware tracker with --depth none (its 2D twin)."),
    seed: int = typer.Option(0, help="Seed of synthetic scenarios."),
) -> None:
    """Score trackers on sequences with TrackEval: one table (Markdown, CSV) and a radar chart."""
    from .bench import radar_chart, run_bench, variants_with_ablation, write_tables

    names = [t.strip() for t in trackers.split(",") if t.strip()]
    for t in names:
        if t not in TRACKERS:
            fail(f"unknown tracker {t!r}; choose from {', '.join(TRACKERS)}")
    specs = sources or [f"synthetic:{name}" for name in SCENARIOS]
    try:
        srcs = [s for spec in specs for s in open_sources(spec, seed=seed)]
    except SequenceError as exc:
        fail(str(exc))
    _check_writable(out / "bench.md")
    variants = variants_with_ablation(names, ablation)
    typer.echo(f"{len(srcs)} sequences x {len(variants)} trackers", err=True)
    try:
        result = run_bench(srcs, variants, out, detector, on_run=lambda v, s, r: typer.echo(f"  {s} / {v}: {r.frames} frames", err=True))
    except (PlanError, SequenceError, DetectorError, DepthError, ValueError) as exc:
        fail(str(exc))
    md, csv_path = write_tables(result, variants, out)
    png = radar_chart(result, variants, out / "radar.png")
    typer.echo(md.read_text())
    typer.echo(f"tables: {md}, {csv_path}; chart: {png}")


@app.command("trackers")
def list_trackers() -> None:
    """List the trackers and their settings with defaults."""
    for name, (config_cls, _, desc) in TRACKERS.items():
        typer.echo(f"{name}: {desc}")
        for f in dataclasses.fields(config_cls):
            typer.echo(f"    {f.name} = {getattr(make_config(name), f.name)!r}")


if __name__ == "__main__":  # pragma: no cover
    app()
