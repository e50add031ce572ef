"""The ``sort3d-viz`` command line: run a tracker into a recording, view it, export scenes."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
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
from .errors import SequenceError
from .motchallenge import write_sequence
from .outputs import OutputError
from .pipeline import DetectionError, Lane, ResultsWriter, run_lanes
from .recording import RecordingFile, RecordingOptions
from .peers import PEERS, PeerError
from .runner import PlanError, SourcePlan, lane_names, lane_tracker, plan_source
from .sources import DEFAULT_SOURCE, open_sources, source_slug
from .synthetic import SCENARIOS, SyntheticSource

app = typer.Typer(
    help="Depth-aware SORT tracking with a Rerun debugger: see why identities are lost.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is shown as written: "[[trackers]]" is TOML, not markup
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
    fields = {f.name: f for f in dataclasses.fields(TRACKERS[tracker].config)}
    out: dict[str, Any] = {}
    for item in settings:
        name, sep, raw = item.partition("=")
        if not sep or name not in fields:
            fail(f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(fields)}")
        default = getattr(TRACKERS[tracker].config(), name)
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
    tracker: str = typer.Option(DEFAULT_TRACKER, "--tracker", "-t", help="Tracker, or several comma-separated to compare side by side: " + "; ".join(f"{k} = {v[2]}" for k, v in TRACKERS.items()) + "; and, with the [peers] extra, roboflow's " + ", ".join(PEERS) + "."),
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
    """Track SOURCE and write a Rerun recording of every association decision.

    Several trackers (``-t sort2d,depth``) run over the same detections into one recording, side by side.
    """
    names = [t.strip() for t in tracker.split(",") if t.strip()]
    for t in names:
        if t not in lane_names():
            fail(f"unknown tracker {t!r}; choose from {', '.join(lane_names())}")
    per_tracker = _settings_for(names, settings)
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
    with _sigterm_as_interrupt():
        for src in sources:
            try:  # detector and depth once per source, a tracker per lane
                sp = plan_source(src, detector, depth, min_score, DescriptorConfig(statistic=depth_statistic))  # type: ignore[arg-type]
                trackers = {t: lane_tracker(sp, t, per_tracker[t]) for t in names}
            except (PlanError, PeerError, SequenceError, DetectorError, DepthError, ValueError) as exc:
                fail(str(exc))
            stem = run_name(src, names, detector, depth, settings, seed)
            rec_path = (out / f"{stem}.rrd" if many else out) if out is not None else RECORDINGS_DIR / f"{stem}.rrd"
            _run_one(sp, trackers, rec_path, results, many, options)


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM ends a run as Ctrl-C does: the outputs are kept under their interrupted names."""

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_name(src: Any, trackers: list[str], detector: str, depth: str, settings: list[str], seed: int) -> str:
    """The default file stem of a run: source, trackers, and detector, depth and settings when not the defaults.

    Runs that differ in any of them get different files; the same run again replaces its own.
    """
    parts = [source_slug(src) + (f"-seed{seed}" if src.info.name.startswith("synthetic-") and seed else ""), "+".join(trackers)]
    if detector != "auto":
        parts.append("det_" + (Path(detector).stem if detector.endswith(".onnx") else detector))
    if depth != "auto":
        parts.append("depth_" + (Path(depth.partition(":")[2]).stem if depth.startswith("model:") else depth))
    parts += [item.replace("=", "") for item in sorted(settings)]
    return "".join(c if c.isalnum() or c in "-_+.," else "_" for c in "-".join(parts))


def _run_one(sp: SourcePlan, trackers: dict[str, Any], rec_path: Path, results: Path | None, many: bool, options: RecordingOptions) -> None:
    """One planned source through every lane into one recording (and results files); outputs land only when complete."""
    src, names = sp.source, list(trackers)
    slug = source_slug(src)
    writers: list[ResultsWriter] = []
    try:
        for t in names:
            if results is not None:
                seq_name = src.info.name if sp.results_format == "mot" else getattr(src, "seq", slug)
                name = f"{seq_name}.txt" if len(names) == 1 else f"{seq_name}-{t}.txt"
                res_path = results / name if (many or len(names) > 1) else results
                writers.append(ResultsWriter(res_path, sp.results_format, src.info.camera))
        recording = RecordingFile(rec_path, src.info, names, options, depth_maps=sp.shows_depth_maps)
    except OutputError as exc:
        for w in writers:
            w.close("failed")
            w.staged.final.unlink(missing_ok=True)  # type: ignore[union-attr]  # nothing was written
        fail(str(exc))
    recording.hold()
    lanes, sinks_of = [], {}
    for k, t in enumerate(names):
        sink = recording.sink(t)
        sinks_of[t] = sink
        lanes.append(Lane(trackers[t], [sink] + ([writers[k]] if writers else [])))
    label = "+".join(names)
    try:
        summaries = run_lanes(src, lanes, sp.depth, sp.detector, progress=_progress(f"{src.info.name} / {label}", src.info.length))
    except (SequenceError, DetectorError, DepthError, DetectionError, ValueError) as exc:
        recording.release("failed")
        typer.echo(f"error: {exc}", err=True)
        kept = ", ".join(str(x) for x in [recording.final_path] + [w.staged.final for w in writers])
        typer.echo(f"kept what was tracked before the error in {kept}; {rec_path} is untouched", err=True)
        raise typer.Exit(2)
    except KeyboardInterrupt:
        recording.release("interrupted")
        kept = ", ".join(str(x) for x in [recording.final_path] + [w.staged.final for w in writers])
        typer.echo(f"\ninterrupted; the frames tracked so far are in {kept}; {rec_path} is untouched", err=True)
        raise typer.Exit(130)
    table = _summary(src.info.name, sp, summaries, sinks_of, recording)
    recording.release()
    typer.echo(table)
    again = " (replaced the earlier one)" if recording.staged.replaced else ""
    typer.echo(f"recording: {rec_path} ({rec_path.stat().st_size / 1e6:.1f} MB){again}; open it with: sort3d-viz view {rec_path}")
    for w in writers:
        typer.echo(f"results: {w.path}" + (" (replaced the earlier one)" if w.staged.replaced else ""))


def _settings_for(names: list[str], settings: list[str]) -> dict[str, dict[str, Any]]:
    """``--set`` values typed per tracker; a setting goes to every tracker that has it."""
    out: dict[str, dict[str, Any]] = {t: {} for t in names}
    ours = [t for t in names if t in TRACKERS]
    for item in settings:
        name = item.partition("=")[0]
        owners = [t for t in ours if name in {f.name for f in dataclasses.fields(TRACKERS[t].config)}]
        if not owners:
            if not ours:
                fail(f"--set {item!r}: the peer trackers run with their own defaults")
            _parse_settings(ours[0], [item])  # fails with the list of valid names
        for t in owners:
            out[t].update(_parse_settings(t, [item]))
    return out


def _summary(name: str, sp: SourcePlan, summaries: list, sinks_of: dict, recording: RecordingFile) -> str:
    """The end-of-run table, from each lane's analysis; with several trackers it is also stored in the recording."""
    from .events import avoided_switches

    evs = {s.tracker: s.analysis.events for s in summaries}
    avoided = avoided_switches(evs) if len(summaries) > 1 else {}
    lines = [f"{name} ({sp.detector_name} detections, {sp.depth.name} depth): {summaries[0].frames} frames", ""]
    has_truth = summaries[0].id_switches is not None
    head = "| tracker | tracks |" + (" ID switches | fragmentations | switches the others avoided |" if has_truth else "")
    lines += [head, "|---|---|" + ("---|---|---|" if has_truth else "")]
    for s in summaries:
        row = f"| {s.tracker} | {s.tracks} |"
        if has_truth:
            row += f" {s.analysis.id_switches} | {s.analysis.fragmentations} | {len(avoided.get(s.tracker, [])) if len(summaries) > 1 else '–'} |"
        lines.append(row)
    table = "\n".join(lines)
    if len(summaries) > 1:
        for t, marks in avoided.items():
            sinks_of[t].mark_avoided(marks)
        recording.log_summary(table)
    return table


@app.command()
def view(
    recording: Path = typer.Argument(..., help="A .rrd file written by sort3d-viz run."),
    web: bool = typer.Option(False, "--web", help="Serve the bundled web viewer on localhost instead of opening a window."),
    port: int = typer.Option(0, help="Web viewer port (with --web); 0 picks a free one."),
) -> None:
    """Open a recording in the Rerun viewer, on the frame timeline at its first frame."""
    from .recording.readback import lane_facts
    from .viewer import free_port, web_viewer_link

    if not recording.is_file():
        fail(f"{recording}: no such recording")
    try:
        facts = lane_facts(recording)
    except Exception as exc:  # the reader raises various errors for non-rrd files
        fail(f"{recording}: not a readable Rerun recording ({exc})")
    first = min((f.get("first_frame", 1) for f in facts.values()), default=1)
    cmd = [sys.executable, "-m", "rerun", str(recording)]
    if web:
        web_port, grpc_port = port or free_port(), free_port()
        cmd += ["--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web_port), "--port", str(grpc_port)]
        typer.echo(f"open {web_viewer_link(web_port, grpc_port, first)}")
        typer.echo("(add &renderer=webgl to the link if the page stays blank without a GPU; Ctrl-C to stop)")
    # Its own process group, so that stopping this command stops the viewer binary it starts as well.
    viewer = subprocess.Popen(cmd, stderr=subprocess.DEVNULL if web else None, start_new_session=True)
    code = 0
    try:
        with _sigterm_as_interrupt():
            code = viewer.wait()
    except KeyboardInterrupt:
        pass
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(viewer.pid, signal.SIGTERM)  # no server left behind
        viewer.wait()
    raise typer.Exit(code)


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
    peers: bool = typer.Option(True, help="Also run roboflow's SORT, ByteTrack, OC-SORT and BoT-SORT when the [peers] extra is installed."),
    seed: int = typer.Option(0, help="Seed of synthetic scenarios."),
) -> None:
    """Score trackers on sequences with TrackEval: one table (Markdown, CSV) and a radar chart."""
    from .bench import radar_chart, run_bench, variants_with_ablation, write_tables
    from .peers import available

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
    _check_writable(out / "bench.md")
    variants = variants_with_ablation(names, ablation)
    typer.echo(f"{len(srcs)} sequences x {len(variants)} trackers", err=True)
    try:
        result = run_bench(srcs, variants, out, detector, on_run=lambda v, s, r: typer.echo(f"  {s} / {v}: {r.frames} frames", err=True))
    except (PlanError, PeerError, SequenceError, DetectorError, DepthError, ValueError) as exc:
        fail(str(exc))
    md, csv_path = write_tables(result, variants, out)
    png = radar_chart(result, variants, out / "radar.png")
    typer.echo(md.read_text())
    typer.echo(f"tables: {md}, {csv_path}; chart: {png}")


@app.command()
def events(
    recording: Path = typer.Argument(..., help="A .rrd written by sort3d-viz run on a sequence with ground truth."),
    kind: list[str] = typer.Option([], "--kind", "-k", help="Only these kinds: id_switch, fragmentation, lost, recovered, occlusion (repeatable)."),
    track: int = typer.Option(None, help="Only events involving this track id (new or old)."),
    gt: int = typer.Option(None, help="Only events of this ground-truth person."),
    frames: str = typer.Option(None, help="Only frames A:B (inclusive; either end may be left out)."),
    tracker: str = typer.Option(None, help="Only this tracker's events (comparison recordings)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object per line instead of text."),
) -> None:
    """List the events stored in a recording, with frames and causes, without opening the viewer."""
    import json

    from .events import EVENT_KINDS, Event
    from .recording.readback import event_rows, lane_facts

    if not recording.is_file():
        fail(f"{recording}: no such recording")
    bad = [k for k in kind if k not in EVENT_KINDS]
    if bad:
        fail(f"--kind {bad[0]!r}: choose from {', '.join(EVENT_KINDS)}")
    lo, hi = -(10**9), 10**9
    if frames:
        a, sep, b = frames.partition(":")
        try:
            lo = int(a) if a else lo
            hi = int(b) if b else (hi if sep else lo)
        except ValueError:
            fail(f"--frames {frames!r}: expected A:B with whole numbers")
    try:
        rows = event_rows(recording)
        facts = lane_facts(recording)
    except Exception as exc:  # the reader raises various errors for non-rrd files
        fail(f"{recording}: not a readable Rerun recording ({exc})")
    if not facts:
        fail(f"{recording}: holds no tracker lanes (not written by sort3d-viz run?)")
    if tracker is not None and tracker not in facts:
        fail(f"--tracker {tracker!r}: {recording} holds {', '.join(facts)}")
    lanes = [tracker] if tracker is not None else list(facts)
    if not any(facts[t].get("frames_with_truth") for t in lanes):
        fail(f"{recording}: the run had no ground truth, so there are no events to list (events need gt/gt.txt or a synthetic scene)")
    rows = [
        r for r in rows
        if (not kind or r["kind"] in kind) and lo <= r["frame"] <= hi
        and (track is None or track in (r.get("track"), r.get("old_track")))
        and (gt is None or r.get("gt_id") == gt) and (tracker is None or r.get("tracker") == tracker)
    ]
    for r in rows:
        if as_json:
            typer.echo(json.dumps(r))
            continue
        event = Event(**{k: r[k] for k in ("frame", "kind", "gt_id", "track", "old_track", "other_gt", "cause") if r.get(k) is not None})
        lane = f"[{r['tracker']}] " if r.get("tracker") else ""
        typer.echo(lane + event.line())  # the same line as the recording's WARN log
    if not as_json:
        typer.echo(f"{len(rows)} events", err=True)


@app.command("eval")
def eval_cmd(
    gt: Path = typer.Argument(..., help="Ground truth: a MOTChallenge sequence folder, a folder of them, or a KITTI training root."),
    results: list[Path] = typer.Argument(..., help="Results: a file (one sequence) or a folder of <sequence>.txt, one per tracker; named after the file or folder."),
    benchmark: str = typer.Option("auto", help="MOT15, MOT16, MOT17, MOT20 or KITTI; auto reads the ground truth's layout."),
    kitti_3d: bool = typer.Option(False, "--kitti-3d", help="KITTI: also match by 3D centre distance (within 1 m for CLEAR)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
    as_csv: bool = typer.Option(False, "--csv", help="Print CSV instead of a table."),
) -> None:
    """HOTA (DetA, AssA, LocA), MOTA, MOTP, IDF1, IDSW, MT, ML and Frag, computed by TrackEval."""
    import json

    from .evaluation import SCORES, EvaluationError, evaluate, evaluate_kitti, evaluate_kitti_3d
    from .kitti import kitti_sequences
    from .motchallenge import gt_layout, is_sequence_folder, read_seqinfo

    if not gt.exists():
        fail(f"{gt}: no such ground-truth folder")
    kitti = (gt / "label_02").is_dir()
    if kitti:
        seqs = {}
        seqmap = gt.parent / "evaluate_tracking.seqmap.val"
        official = {ln.split()[0]: int(ln.split()[3]) for ln in seqmap.read_text().splitlines() if ln.strip()} if seqmap.exists() else {}
        for seq in kitti_sequences(gt) or sorted(p.stem for p in (gt / "label_02").glob("*.txt")):
            rows = (gt / "label_02" / f"{seq}.txt").read_text().splitlines()
            seqs[seq] = official.get(seq, 1 + max((int(r.split()[0]) for r in rows if r.strip()), default=0))
        root = gt
    else:
        folders = [gt] if is_sequence_folder(gt) else sorted(p for p in gt.iterdir() if is_sequence_folder(p))
        try:
            seqs = {f.name: read_seqinfo(f).length for f in folders if read_seqinfo(f) is not None}
        except SequenceError as exc:
            fail(str(exc))
        if not seqs:
            fail(f"{gt}: no sequence with seqinfo.ini and gt/gt.txt")
        root = gt.parent if is_sequence_folder(gt) else gt
    files: dict[str, dict[str, Path]] = {}
    for r in results:
        if not r.exists():
            fail(f"{r}: no such results file or folder")
        name = r.stem if r.is_file() else (r.parent.name if r.name == "data" else r.name)
        if r.is_file():
            if len(seqs) != 1:
                fail(f"{r}: a single results file needs a single ground-truth sequence; pass a folder of <sequence>.txt")
            files[name] = {next(iter(seqs)): r}
        else:
            files[name] = {s: r / f"{s}.txt" for s in seqs if (r / f"{s}.txt").exists()}
    wanted = set.intersection(*(set(v) for v in files.values()))
    if not wanted:
        fail("no sequence has results from every tracker")
    seqs = {s: n for s, n in seqs.items() if s in wanted}
    files = {t: {s: p for s, p in v.items() if s in wanted} for t, v in files.items()}
    if benchmark == "auto":
        benchmark = "KITTI" if kitti else (gt_layout(root / next(iter(seqs)) / "gt" / "gt.txt") or "MOT15")
    try:
        if benchmark == "KITTI":
            scores = {f"{t} (2D)": v for t, v in evaluate_kitti(root, seqs, files).items()}
            if kitti_3d:
                scores.update({f"{t} (3D)": v for t, v in evaluate_kitti_3d(root, seqs, files).items()})
        else:
            scores = evaluate(root, seqs, files, benchmark=benchmark)
    except (EvaluationError, OSError) as exc:
        fail(str(exc))
    except Exception as exc:  # TrackEval's own errors name the bad file or frame
        fail(f"TrackEval could not score these results: {str(exc).splitlines()[0]}")
    if as_json:
        typer.echo(json.dumps(scores, indent=2))
        return
    rows = [(t, s, m) for t, per in scores.items() for s, m in per.items()]
    if as_csv:
        typer.echo("tracker,sequence," + ",".join(SCORES))
        for t, s, m in rows:
            typer.echo(f"{t},{s}," + ",".join(f"{m[k]:.3f}" for k in SCORES))
        return
    typer.echo(f"{'tracker':<20} {'sequence':<24} " + " ".join(f"{k:>7}" for k in SCORES))
    for t, s, m in rows:
        typer.echo(f"{t:<20} {s:<24} " + " ".join(f"{m[k]:>7.2f}" if k not in ("IDSW", "MT", "ML", "Frag") else f"{m[k]:>7.0f}" for k in SCORES))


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

    from .bench import write_tables
    from .sweep import SweepError, load_grid, run_sweep

    if not grid.is_file():
        fail(f"{grid}: no such grid file")
    if workers < 1:
        fail("--workers must be at least 1")
    try:
        g = load_grid(grid)
    except SweepError as exc:
        fail(str(exc))
    _check_writable(out / "sweep.md")
    start = time.perf_counter()
    try:
        result = run_sweep(g, out, workers, cluster, on_run=lambda v, s, r: typer.echo(f"  {s} / {v}: {r.frames} frames", err=True), record=record)
    except (SweepError, PlanError, SequenceError, DetectorError, DepthError, ValueError, OSError) as exc:
        fail(str(exc))
    md, csv_path = write_tables(result, g.variants, out)
    md = md.rename(out / "sweep.md")
    csv_path = csv_path.rename(out / "sweep.csv")
    typer.echo(md.read_text())
    where = f"cluster {cluster}" if cluster else f"{workers} local process{'es' if workers > 1 else ''}"
    typer.echo(f"{len(g.variants)} settings on {where} in {time.perf_counter() - start:.1f} s; tables: {md}, {csv_path}")
    if record:
        typer.echo(f"recordings: {out / 'recordings'} (one per run)")


@app.command("trackers")
def list_trackers() -> None:
    """List the trackers and their settings: default, and what each one means (units included)."""
    import textwrap

    from .config_docs import field_docs

    for name, (config_cls, _, desc) in TRACKERS.items():
        typer.echo(f"{name}: {desc}")
        docs = field_docs(config_cls)
        for f in dataclasses.fields(config_cls):
            typer.echo(f"    {f.name} = {getattr(make_config(name), f.name)!r}")
            if f.name in docs:
                typer.echo(textwrap.fill(docs[f.name], width=100, initial_indent=" " * 8, subsequent_indent=" " * 8))


if __name__ == "__main__":  # pragma: no cover
    app()
