"""One planned source through its lanes into its files: the recording, the results files, the scores.

What ``run`` does to each source, outside the CLI (which only parses, prints and exits): outputs are
staged and land only when complete; a failed or interrupted run raises with the files that keep what
was tracked, so the caller can say where they are.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ContextManager

from .errors import USER_ERRORS
from .interpolation import max_gap_frames
from .lane_tracker import LaneTracker
from .outputs import OutputError
from .pipeline import Lane, RunSummary, run_lanes
from .recording import RecordingFile, RecordingOptions, RecordingSink
from .results_writer import ResultsWriter
from .run_report import avoided, run_scores, summary_json, summary_table, tracking_warnings
from .run_scores import RunScoring
from .runner import SourcePlan
from .run_naming import results_stem


class RunFailed(Exception):
    """The run stopped on an error part-way (the message says which); ``kept`` hold what was tracked before it
    (``tracked`` False: the frames were all tracked, and the files hold what could be written)."""

    def __init__(self, message: str, target: Path, kept: list[Path], tracked: bool = True) -> None:
        super().__init__(message)
        self.target, self.kept, self.tracked = target, kept, tracked


class RunInterrupted(Exception):
    """Ctrl-C during the run; ``kept`` hold the frames tracked so far."""

    def __init__(self, target: Path, kept: list[Path]) -> None:
        super().__init__("interrupted")
        self.target, self.kept = target, kept


@dataclass
class RunOutput:
    """What a complete run wrote and scored, for the caller to print."""

    recording: Path
    replaced: bool  #: an earlier recording of the same name was replaced
    results: list[tuple[Path, bool]]  #: each results file, and whether it replaced an earlier one
    summaries: list[RunSummary]
    table: str  #: the summary table (with TrackEval's scores when there is ground truth)
    notes: list[str]  #: what the user should know (scoring notes, tracking warnings)
    json: dict[str, Any]  #: the summary as ``--json`` prints it
    pipeline_s: float  #: seconds the frames took
    finish_s: float  #: seconds finishing the files took


def track_to_files(sp: SourcePlan, trackers: dict[str, LaneTracker], rec_path: Path, results: Path | None, many: bool,
                   options: RecordingOptions, feed: Callable[[Any], Callable[[Iterable], Iterable]],
                   stopping: ContextManager[Any] | None = None) -> RunOutput:
    """Track ``sp``'s source with each of ``trackers`` (by lane name) into ``rec_path`` and, with ``results``,
    a results file per lane (a folder when ``many`` sources or lanes). ``stopping`` is entered around the
    run (a live source's Ctrl-C that completes the outputs) and what it yields goes to ``feed``, which gives
    the wrapper of the frames (a progress bar that stops reading once told).

    Raises ``OutputError`` before anything is tracked when an output cannot be written, ``RunFailed`` or
    ``RunInterrupted`` when the run stops part-way (its files kept beside the targets, which are untouched).
    """
    src, names = sp.source, list(trackers)
    writers: dict[str, ResultsWriter] = {}  # the user's results files (--results)
    scoring = RunScoring.for_source(src)  # ground truth to score against: each lane's rows go to a file TrackEval reads
    scored: dict[str, ResultsWriter] = {}  # ... a file of the scoring's own where the user asked for none
    gap = max_gap_frames(src.info.fps)
    try:
        try:
            for t in names:
                if results is not None:
                    seq_name = results_stem(src)
                    name = f"{seq_name}.txt" if len(names) == 1 else f"{seq_name}-{t}.txt"
                    res_path = results / name if (many or len(names) > 1 or results.is_dir()) else results
                    writers[t] = ResultsWriter(res_path, sp.results_format, src.info.camera, options.interpolate, gap)
                elif scoring is not None:
                    scoring.results_path(t).parent.mkdir(parents=True, exist_ok=True)
                    scored[t] = ResultsWriter(scoring.results_path(t), sp.results_format, src.info.camera, options.interpolate, gap)
            if options.interpolate:
                options = dataclasses.replace(options, max_gap=gap)
            recording = RecordingFile(rec_path, src.info, names, options, depth_maps=sp.shows_depth_maps)
        except OutputError:
            for w in [*writers.values(), *scored.values()]:
                w.close("failed")
                w.staged.final.unlink(missing_ok=True)  # type: ignore[union-attr]  # nothing was written
            raise
        return _track(sp, trackers, rec_path, recording, writers, scored, scoring, feed, stopping)
    finally:
        if scoring is not None:
            scoring.cleanup()


def _track(sp: SourcePlan, trackers: dict[str, LaneTracker], rec_path: Path, recording: RecordingFile, writers: dict[str, ResultsWriter],
           scored: dict[str, ResultsWriter], scoring: RunScoring | None, feed: Callable[[Any], Callable[[Iterable], Iterable]],
           stopping: ContextManager[Any] | None) -> RunOutput:
    """The run itself, then its table, the switches one lane avoided marked in the others, and the files released."""
    names = list(trackers)
    recording.hold()
    lanes, sinks_of = [], {}
    for k, t in enumerate(names):
        sink = RecordingSink(recording, tracker=t)
        sinks_of[t] = sink
        extra = [w for w in (writers.get(t), scored.get(t)) if w is not None]
        if k == 0 and scoring is not None and scoring.truth is not None:
            extra.append(scoring.truth)  # a synthetic scene's ground truth, gathered once
        lanes.append(Lane(trackers[t], [sink, *extra], name=t))
    def kept() -> list[Path]:  # (where each file went once released: its .failed or .interrupted name)
        return [recording.final_path] + [w.staged.final for w in writers.values()]

    try:
        with stopping or contextlib.nullcontext(None) as stop:
            frames = feed(stop)
            t_run = time.perf_counter()
            summaries = run_lanes(sp.source, lanes, sp.depth, sp.detector, progress=frames)
            t_done = time.perf_counter()
    except (*USER_ERRORS, OutputError) as exc:
        recording.release("failed")
        raise RunFailed(str(exc), rec_path, kept()) from exc
    except KeyboardInterrupt:
        recording.release("interrupted")
        raise RunInterrupted(rec_path, kept()) from None
    scores, score_note = run_scores(scoring, {t: w.path for t, w in {**scored, **writers}.items()})
    table = summary_table(sp, summaries, scores)
    if len(summaries) > 1:  # the comparison's table and the switches one lane avoided go into the recording too
        for t, marks in avoided(summaries).items():
            sinks_of[t].mark_avoided(marks)
        recording.log_summary(table)
    recording.release()
    t_end = time.perf_counter()
    if recording.write_error is not None:  # the last frames could not be written (a full disk)
        raise RunFailed(f"{rec_path}: cannot be written ({recording.write_error})", rec_path, [recording.final_path], tracked=False)
    return RunOutput(
        recording=rec_path, replaced=recording.staged.replaced,
        results=[(w.path, w.staged.replaced) for w in writers.values()], summaries=summaries, table=table,
        notes=([score_note] if score_note else []) + tracking_warnings(summaries),
        json=summary_json(sp, summaries, scores, rec_path, {t: w.path for t, w in writers.items()}),
        pipeline_s=t_done - t_run, finish_s=t_end - t_done,
    )
