"""The frame's association stages as Markdown tables: rows are track ids, columns detections."""

from __future__ import annotations

import numpy as np

from tracker import StageRecord, StepRecord


_CELL = np.array(["~~%.2f~~", "%.2f"], dtype=object)  # a pair outside the gate is struck through
_CHOSEN = "**%.2f ✓**"


def _matrix(stage: StageRecord) -> str:
    """One stage's table, every cost to two decimals. The table is one format string, a cell spec
    each, filled by one ``%`` (a 40 x 30 matrix each frame made this the recording's costliest part)."""
    n = len(stage.det_indices)
    specs = _CELL[np.asarray(stage.allowed, bool).ravel().view(np.uint8)].tolist()
    track_ids = stage.track_ids.tolist()
    row_of = {tid: r for r, tid in enumerate(track_ids)}
    col_of = {det: c for c, det in enumerate(stage.det_indices.tolist())}
    for tid, det in zip(stage.matched_track_ids.tolist(), stage.matched_det_indices.tolist()):
        if tid in row_of and det in col_of:
            specs[row_of[tid] * n + col_of[det]] = _CHOSEN
    head = "| track \\ det | " + " | ".join(f"d{d}" for d in stage.det_indices.tolist()) + " |\n|---|" + "---|" * n + "\n"
    body = "".join(f"| #{tid} | " + " | ".join(specs[r * n:(r + 1) * n]) + " |\n" for r, tid in enumerate(track_ids))
    return head + body % tuple(stage.cost.ravel().tolist())


def cost_markdown(record: StepRecord) -> str:
    """Each stage's cost matrix; the chosen pair is **bold ✓**, pairs outside the gate ~~struck~~."""
    parts = [f"## Frame {record.frame}"]
    for stage in record.stages:
        parts.append(f"### Stage `{stage.name}`\ncost = {stage.cost_label}; gate: {stage.gate}\n")
        if len(stage.track_ids) == 0 or len(stage.det_indices) == 0:
            parts.append(f"_{len(stage.track_ids)} tracks x {len(stage.det_indices)} detections: nothing to assign_\n")
            continue
        parts.append(_matrix(stage))
    if len(record.births):
        parts.append("Births: " + ", ".join(f"#{i} from d{d}" if d >= 0 else f"#{i}" for i, d in zip(record.births, record.birth_det_indices)))
    if record.deaths:
        parts.append("Deaths: " + ", ".join(f"#{d.track_id} ({d.reason})" for d in record.deaths))
    return "\n".join(parts)
