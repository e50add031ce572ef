"""The frame's association stages as Markdown tables: rows are track ids, columns detections."""

from __future__ import annotations

import numpy as np

from tracker import StageRecord, StepRecord


def _matrix(stage: StageRecord) -> str:
    """One stage's table, every cost to two decimals. Costs are formatted in one pass and only the
    marked cells touched after (a 40 x 30 matrix each frame made this the recording's costliest part)."""
    n = len(stage.det_indices)
    values = [f"{c:.2f}" for c in stage.cost.ravel().tolist()]
    cells = list(values)
    for i in np.flatnonzero(~np.asarray(stage.allowed, bool).ravel()).tolist():
        cells[i] = f"~~{values[i]}~~"
    row_of = {tid: r for r, tid in enumerate(stage.track_ids.tolist())}
    col_of = {det: c for c, det in enumerate(stage.det_indices.tolist())}
    for tid, det in zip(stage.matched_track_ids.tolist(), stage.matched_det_indices.tolist()):
        if tid in row_of and det in col_of:
            i = row_of[tid] * n + col_of[det]
            cells[i] = f"**{values[i]} ✓**"
    rows = ["| track \\ det | " + " | ".join(f"d{int(d)}" for d in stage.det_indices) + " |", "|---|" + "---|" * n]
    rows += [f"| #{tid} | " + " | ".join(cells[r * n:(r + 1) * n]) + " |" for r, tid in enumerate(stage.track_ids.tolist())]
    return "\n".join(rows) + "\n"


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
