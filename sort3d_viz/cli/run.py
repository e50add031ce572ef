"""``sort3d-viz run``: track a source into a recording (and results), one lane per tracker."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer

from tracker import DEFAULT_TRACKER, TRACKERS

from ..descriptors import DescriptorConfig
from ..errors import USER_ERRORS, SequenceError
from ..outputs import OutputError
from ..interpolation import InterpolationError, check_available
from ..pipeline import AHEAD_STAGES, SHARED_STAGES
from ..recording import RecordingOptions
from ..peers import PEERS, peer_name
from ..viewer import ViewerError, spawn_viewer, viewer_problem
from ..runner import SourcePlan, lane_kind, lane_tracker, plan_source, unknown_lane
from ..run_naming import lane_labels, output_clash, results_stem, run_name
from ..run_service import RunFailed, RunInterrupted, track_to_files
from ..sources import DEFAULT_SOURCE, open_sources
from ..sources.synthetic import SCENARIOS
from .common import RECORDINGS_DIR, progress_bar, settings_for, sigterm_as_interrupt, stop_on_signal, app, fail
from .side_by_side import run_side_by_side, side_by_side


@app.command()


def run(
    source: str = typer.Argument(DEFAULT_SOURCE, help="synthetic:NAME (" + ", ".join(SCENARIOS) + "), a MOTChallenge sequence or folder of them, a KITTI training root or sequence file, a video, or a folder of images."),
    tracker: str = typer.Option(DEFAULT_TRACKER, "--tracker", "-t", help="Tracker, or several comma-separated to compare side by side: " + "; ".join(f"{k} = {v.description}" for k, v in TRACKERS.items()) + "; with the [peers] extra, roboflow's " + ", ".join(PEERS) + " (or bytetrack, ocsort, botsort); and results:PATH, any tracker's results file (MOTChallenge or KITTI rows) or a folder of them, one per sequence, as a lane."),
    detector: str = typer.Option("auto", help="public (the sequence's own detections), nanodet (shipped), or PATH.onnx (a YOLOv8 export); auto picks public when there are detections."),
    depth: str = typer.Option("auto", help="gt, sensor (depth/ images), geometry (ground plane), detections (KITTI 3D), model:PATH.onnx, or none (2D twins); auto picks the best available."),
    out: str = typer.Option(None, "--out", "-o", help="Recording to write (default recordings/<source>-<tracker>.rrd); a folder when SOURCE holds several sequences or the name ends in /."),
    results: str = typer.Option(None, "--results", help="Also write tracks (MOTChallenge rows, KITTI rows for KITTI); a folder when SOURCE holds several sequences or the name ends in /."),
    settings: list[str] = typer.Option([], "--set", help="Tracker setting NAME=VALUE, repeatable (e.g. --set max_age=20)."),
    seed: int = typer.Option(0, min=0, help="Seed of a synthetic scenario (same seed, same scene)."),
    min_score: float = typer.Option(None, help="Drop detections scoring below this (public detections), or the detector's score threshold."),
    depth_statistic: str = typer.Option("robust", help="Depth range inside a box from a depth map: robust (central-region percentiles) or minmax (the seed's)."),
    no_images: bool = typer.Option(False, "--no-images", help="Leave video frames out of the recording."),
    no_depth: bool = typer.Option(False, "--no-depth", help="Leave depth maps out of the recording."),
    confidence: float = typer.Option(0.95, help="Probability inside the drawn covariance ellipsoids."),
    live: bool = typer.Option(False, "--live", help="Also stream to a viewer while tracking (spawns one; see --connect)."),
    connect: str = typer.Option(None, help="Stream to the viewer already running at this URL (e.g. rerun+http://127.0.0.1:9876/proxy) while tracking."),
    realtime: bool = typer.Option(False, "--realtime", help="Play a recorded source at its frame rate, as if it were live."),
    timings: bool = typer.Option(False, "--timings", help="Print where the time went: opening, each pipeline stage per frame, finishing the files."),
    interpolate: str = typer.Option(None, "--interpolate", metavar="linear|gaussian", help="Offline, after the run: give each reported track the frames it was matched in but not yet reported (waiting to be confirmed) and fill its gaps of up to 1 s, in the results and the recording (linear; gaussian also smooths, as StrongSORT's GSI), for comparing with published offline numbers. Filled boxes are drawn apart from the tracked ones."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON (one object per sequence, a line each) on stdout; the rest goes to stderr."),
    jobs: int = typer.Option(0, "--jobs", "-j", help="Processes that track a folder's sequences side by side: 0 one per core (at most one per sequence), 1 one after another in this process. The outputs are the same either way."),
) -> None:
    """Track SOURCE and write a Rerun recording of every association decision.

    Several trackers (``-t sort2d,depth``) run over the same detections into one recording, side by side.
    """
    started = time.perf_counter()
    names = [peer_name(t.strip()) or t.strip() for t in tracker.split(",") if t.strip()]
    for t in names:
        if lane_kind(t) is None:
            fail(unknown_lane(t))
    per_tracker = settings_for(names, settings)
    labels = lane_labels(names)
    if depth_statistic not in ("robust", "minmax"):
        fail(f"--depth-statistic {depth_statistic!r}: choose robust or minmax")
    out_path, results_path = _output_path(out), _output_path(results)
    if jobs < 0:
        fail(f"--jobs {jobs}: give 0 (one process per core) or a number of processes")
    if interpolate is not None:
        try:
            check_available(interpolate)
        except InterpolationError as exc:
            fail(str(exc))
    if not 0.0 < confidence < 1.0:
        fail("--confidence must lie strictly between 0 and 1")
    try:
        sources = open_sources(source, seed=seed, min_score=min_score if min_score is not None else float("-inf"))
    except SequenceError as exc:
        fail(str(exc))
    many = len(sources) > 1
    if many:
        rec_stems = [run_name(src, [labels[t] for t in names], detector, depth, settings, seed) for src in sources]
        clash = output_clash(sources, rec_stems) or (output_clash(sources, [results_stem(src) for src in sources]) if results_path else None)
        if clash:
            fail(clash)
    if connect is not None and (problem := viewer_problem(connect)):
        fail(f"--connect {connect!r}: {problem}")
    try:
        live_url = connect if connect is not None else (spawn_viewer() if live else None)
    except ViewerError as exc:
        fail(f"--live: {exc}")
    if live and connect is None:
        typer.echo(f"streaming to the viewer at {live_url}", err=True)
    options = RecordingOptions(confidence=confidence, log_images=not no_images, log_depth=not no_depth, live_url=live_url, interpolate=interpolate)
    request = RunRequest(names, labels, per_tracker, detector, depth, min_score, depth_statistic, settings, seed, out_path, results_path,
                         many, options, realtime, timings, as_json)
    opened = time.perf_counter()
    workers = side_by_side(jobs, sources, streaming=live_url is not None or realtime)
    if workers > 1:
        run_side_by_side(sources, request, workers, track_source)
    else:
        with sigterm_as_interrupt():
            for src in sources:
                track_source(src, request)
    if timings and many:
        how = f" on {workers} processes" if workers > 1 else ""
        typer.echo(f"all {len(sources)} sources{how}: {time.perf_counter() - started:.1f} s, of which opening them {opened - started:.1f} s")


@dataclass(frozen=True)
class RunRequest:
    """What ``run`` was asked to do to each source: plain data, so a worker process can do it too."""

    names: list[str]
    labels: dict[str, str]
    per_tracker: dict[str, dict[str, Any]]
    detector: str
    depth: str
    min_score: float | None
    depth_statistic: str
    settings: list[str]
    seed: int
    out: Path | None
    results: Path | None
    many: bool
    options: RecordingOptions
    realtime: bool
    timings: bool
    as_json: bool = False


def track_source(src: Any, rq: RunRequest, progress: Callable | None = None) -> None:
    """One source through every lane into its recording and results, with its table (and timings) printed;
    a user mistake or a failed run ends in ``typer.Exit`` as everywhere in the CLI."""
    try:  # detector and depth once per source, a tracker per lane
        sp = plan_source(src, rq.detector, rq.depth, rq.min_score, DescriptorConfig(statistic=rq.depth_statistic))  # type: ignore[arg-type]
        trackers = {rq.labels[t]: lane_tracker(sp, t, rq.per_tracker[t]) for t in rq.names}
    except USER_ERRORS as exc:
        fail(str(exc))
    for note in getattr(src, "notes", ()):
        typer.echo(f"note: {note}", err=True)
    stem = run_name(src, list(trackers), rq.detector, rq.depth, rq.settings, rq.seed)
    rec_path = (rq.out / f"{stem}.rrd" if rq.many or rq.out.is_dir() else rq.out) if rq.out is not None else RECORDINGS_DIR / f"{stem}.rrd"
    spent = _run_one(sp, trackers, rec_path, rq.results, rq.many, rq.options, rq.realtime, progress, rq.as_json)
    if rq.timings:
        typer.echo(spent)


def _output_path(given: str | None) -> Path | None:
    """``-o`` / ``--results`` as typed: a name ending in ``/`` is a folder (made now), whatever the number of sequences."""
    if given is None:
        return None
    if given.endswith(("/", os.sep)):
        try:
            Path(given).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            fail(f"{given}: cannot make this folder ({exc.strerror or exc})")
    return Path(given)


def _run_one(sp: SourcePlan, trackers: dict[str, Any], rec_path: Path, results: Path | None, many: bool, options: RecordingOptions,
             realtime: bool = False, progress: Callable | None = None, as_json: bool = False) -> str:
    """One planned source through every lane (``run_service.track_to_files``), its table and files printed, a
    failure said in a line or two with where the tracked frames were kept. Returns where the time went."""
    src, label = sp.source, "+".join(trackers)
    stopping = stop_on_signal() if src.offers.live else None  # a camera or stream ends when the user stops it

    def feed(stop: Any) -> Callable:
        return progress or progress_bar(f"{src.info.name} / {label}", src.info.length, src.info.fps if realtime else None, stop)

    try:
        done = track_to_files(sp, trackers, rec_path, results, many, options, feed, stopping)
    except OutputError as exc:  # an output that cannot be written: nothing was tracked
        fail(str(exc))
    except RunFailed as exc:
        typer.echo(f"error: {exc}", err=True)
        what = "what was tracked before the error" if exc.tracked else "what was written"
        typer.echo(f"kept {what} in {', '.join(map(str, exc.kept))}; {exc.target} is untouched", err=True)
        raise typer.Exit(2)
    except RunInterrupted as exc:
        typer.echo(f"\ninterrupted; the frames tracked so far are in {', '.join(map(str, exc.kept))}; {exc.target} is untouched", err=True)
        raise typer.Exit(130)
    again = " (replaced the earlier one)" if done.replaced else ""
    lines = [f"recording: {rec_path} ({rec_path.stat().st_size / 1e6:.1f} MB){again}; open it with: sort3d-viz view {rec_path}"]
    lines += [f"results: {path}" + (" (replaced the earlier one)" if replaced else "") for path, replaced in done.results]
    if as_json:  # the summary alone on stdout, one object per source; what a person reads goes to stderr
        typer.echo(json.dumps(done.json))
        for line in done.notes + lines:
            typer.echo(line, err=True)
    else:
        typer.echo(done.table)
        for line in done.notes:
            typer.echo(line, err=True)
        for line in lines:
            typer.echo(line)
    return _timings(done.summaries, done.pipeline_s, done.finish_s)


def _timings(summaries: list, pipeline_s: float, finish_s: float) -> str:
    """One line of the split: ms per frame by stage (shared stages once, lane stages summed over lanes).

    When the shared stages ran a frame ahead in their own thread, they are given apart, with how long
    the lanes waited for them: the wall time is then the lanes' stages, that wait and the rest."""
    frames = max(summaries[0].frames, 1)
    per = {k: summaries[0].timings.get(k, 0.0) for k in SHARED_STAGES}
    lane = {k: sum(s.timings.get(k, 0.0) for s in summaries) for k in ("track", "scoring", "sinks")}

    def ms(parts: dict[str, float]) -> str:
        return " | ".join(f"{k} {1000 * v / frames:.2f}" for k, v in parts.items())

    if summaries[0].overlapped:  # the shared stages not run ahead (image motion) go with the lanes' thread
        waited = summaries[0].timings.get("waited", 0.0)
        lane = {**{k: per.pop(k) for k in SHARED_STAGES if k not in AHEAD_STAGES}, **lane}
        rest = pipeline_s - sum(lane.values()) - waited
        split = (f"{ms(per)} (a frame ahead, in a second thread); {ms(lane)} | waiting for the next frame "
                 f"{1000 * waited / frames:.2f} | other {1000 * rest / frames:.2f}")
    else:
        rest = pipeline_s - sum(per.values()) - sum(lane.values())
        split = f"{ms({**per, **lane})} | other {1000 * rest / frames:.2f}"
    return (f"timings, ms per frame over {frames} frames: {split}; "
            f"{frames / pipeline_s:.0f} frames/s; finishing the files {finish_s:.1f} s")
