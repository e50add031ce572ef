"""A diff of two runs as a layer over run B: opened together with B's recording it adds the changes
to B's events log (click one to jump to its frame) and a marker where each happened."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from ..diff import RunDiff
from ..outputs import StagedFile
from . import layout as L

_APPEARED, _GONE = (255, 64, 64), (64, 200, 255)  # only in B: red; only in A: blue


def write_diff_layer(path: Path, diff: RunDiff, recording_id: str, lane: str) -> Path:
    """Write ``diff`` into a ``.rrd`` sharing ``recording_id`` with run B, under B's ``lane`` (``""``: a single-lane run)."""
    staged = StagedFile(Path(path))
    rec = rr.RecordingStream("sort3d-viz", recording_id=recording_id)
    rec.save(staged.temp)
    log_path = f"{L.lane_path(lane, L.EVENTS)}/diff"
    marks = f"{L.lane_path(lane, L.MARKERS_2D)}/diff"
    outcome = "failed"
    try:
        rec.log(f"{log_path}/table", rr.TextDocument(diff.table(), media_type=rr.MediaType.MARKDOWN), static=True)
        by_frame: dict[int, list] = {}
        for c in diff.changes:
            by_frame.setdefault(c.frame, []).append(c)
        for frame, changes in sorted(by_frame.items()):
            rec.set_time("frame", sequence=frame)
            for c in changes:
                level = rr.TextLogLevel.WARN if c.change == "appeared" else rr.TextLogLevel.INFO
                rec.log(log_path, rr.TextLog(f"{c.line()}  [{c.other_line()}]", level=level))
            shown = [c for c in changes if _placed(c.event)]
            if shown:
                rec.log(marks, rr.Points2D(
                    [[c.event["u"], c.event["v"]] for c in shown], radii=14.0,
                    colors=[_APPEARED if c.change == "appeared" else _GONE for c in shown],
                    labels=[("+" if c.change == "appeared" else "-") + c.kind.replace("_", " ") for c in shown],
                ))
            rec.set_time("frame", sequence=frame + 1)
            rec.log(marks, rr.Clear(recursive=False))  # a marker stays on its frame only
        outcome = "done"
    finally:
        rec.flush()
        rec.disconnect()
        staged.finish(outcome)
    return staged.target


def _placed(event: dict) -> bool:
    """Whether an event row has an image point to mark."""
    u, v = event.get("u"), event.get("v")
    return u is not None and v is not None and bool(np.isfinite(u) and np.isfinite(v))
