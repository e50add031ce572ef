"""What a run says when it ends: its table (tracks, switches, TrackEval's scores), warnings, and the same as JSON."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .events import Event, avoided_switches
from .evaluation import EvaluationError
from .pipeline import RunSummary
from .run_scores import RUN_SCORES, RunScoring
from .runner import SourcePlan

#: TrackEval's scores that are counts (given as integers in JSON)
COUNTS = ("IDSW", "MT", "ML", "Frag")
#: a lane reporting fewer boxes than this share of the detections it was given is warned about
FEW_BOXES_SHARE = 0.1
#: a lane whose boxes sit on fewer of the frames' detections than this share (of at least ``OFF_DETECTIONS_ROWS``
#: boxes) holds another sequence's results: a tracker's boxes sit on its detections but when they coast
OFF_DETECTIONS_SHARE, OFF_DETECTIONS_ROWS = 0.1, 50


def run_scores(scoring: RunScoring | None, results: dict[str, Path]) -> tuple[dict[str, dict[str, float]], str | None]:
    """Each lane's TrackEval scores, or none and a one-line note saying why they could not be computed."""
    if scoring is None:
        return {}, None
    try:
        return scoring.scores(results), None
    except EvaluationError as exc:
        return {}, f"note: the run was not scored ({exc})"


def avoided(summaries: list[RunSummary]) -> dict[str, list[tuple[Event, list[str]]]]:
    """The switches each lane made that another lane avoided (several lanes only)."""
    return avoided_switches({s.tracker: s.analysis.events for s in summaries}) if len(summaries) > 1 else {}


def summary_table(sp: SourcePlan, summaries: list[RunSummary], scores: dict[str, dict[str, float]]) -> str:
    """The end-of-run Markdown table, from each lane's analysis and, with ground truth, TrackEval's scores."""
    lines = [f"{sp.source.info.name} ({sp.detector_name} detections, {sp.depth.name} depth): {summaries[0].frames} frames", ""]
    has_truth = summaries[0].id_switches is not None
    score_names = list(RUN_SCORES) if scores else []
    head = "| tracker | tracks |" + (" ID switches | fragmentations | switches the others avoided |" if has_truth else "")
    head += "".join(f" {m} |" for m in score_names)
    lines += [head, "|---|---|" + ("---|---|---|" if has_truth else "") + "---|" * len(score_names)]
    others = avoided(summaries)
    for s in summaries:
        row = f"| {s.tracker} | {s.tracks} |"
        if has_truth:
            row += f" {s.analysis.id_switches} | {s.analysis.fragmentations} | {len(others.get(s.tracker, [])) if len(summaries) > 1 else '–'} |"
        mine = scores.get(s.tracker, {})
        row += "".join(f" {mine[m]:.2f} |" if m in mine else " – |" for m in score_names)
        lines.append(row)
    return "\n".join(lines)


def tracking_warnings(summaries: list[RunSummary]) -> list[str]:
    """One line per lane that tracked nothing, or far fewer boxes than it was given: a setting or a score threshold to check."""
    out = []
    if summaries and summaries[0].completed and summaries[0].frames and not summaries[0].detections:
        return [f"warning: {summaries[0].frames:,} frames but not one detection to track "
                "(an empty det.txt, or --min-score above every detection's score?)"]
    for s in summaries:
        if not s.detections or not s.completed:
            continue
        if s.reported == 0:
            out.append(f"warning: {s.tracker} reported no tracks from {s.detections:,} detections "
                       "(check --min-score and settings such as min_hits and the detection score thresholds)")
        elif s.reported < FEW_BOXES_SHARE * s.detections:
            out.append(f"warning: {s.tracker} reported {s.reported:,} boxes from {s.detections:,} detections "
                       f"({100 * s.reported / s.detections:.0f}%): most detections never became tracks")
        if s.reported >= OFF_DETECTIONS_ROWS and s.on_detections < OFF_DETECTIONS_SHARE * s.reported:
            out.append(f"warning: {s.tracker}: only {100 * s.on_detections / s.reported:.0f}% of its {s.reported:,} boxes sit on "
                       "this sequence's detections; are these results of this sequence?")
    return out


def summary_json(sp: SourcePlan, summaries: list[RunSummary], scores: dict[str, dict[str, float]], recording: Path | None,
                 results: dict[str, Path]) -> dict[str, Any]:
    """The run summary as plain data (``run --json``): the source, then per lane its counts and scores."""
    others = avoided(summaries)
    lanes = []
    for s in summaries:
        lane: dict[str, Any] = {"tracker": s.tracker, "tracks": s.tracks, "detections": s.detections, "boxes": s.reported}
        if s.id_switches is not None:
            lane.update(id_switches=s.analysis.id_switches, fragmentations=s.analysis.fragmentations)
            if len(summaries) > 1:
                lane["switches_the_others_avoided"] = len(others.get(s.tracker, []))
        lane["scores"] = {m: int(v) if m in COUNTS else v for m, v in scores.get(s.tracker, {}).items()}
        if s.tracker in results:
            lane["results"] = str(results[s.tracker])
        lanes.append(lane)
    return {"sequence": sp.source.info.name, "detector": sp.detector_name, "depth": sp.depth.name, "frames": summaries[0].frames,
            "completed": all(s.completed for s in summaries), "recording": str(recording) if recording else None, "lanes": lanes}
