"""The frame's association stages as Markdown tables: rows are track ids, columns detections."""

from __future__ import annotations

from tracker import StepRecord


def cost_markdown(record: StepRecord) -> str:
    """Each stage's cost matrix; the chosen pair is **bold ✓**, pairs outside the gate ~~struck~~."""
    parts = [f"## Frame {record.frame}"]
    for stage in record.stages:
        parts.append(f"### Stage `{stage.name}`\ncost = {stage.cost_label}; gate: {stage.gate}\n")
        if len(stage.track_ids) == 0 or len(stage.det_indices) == 0:
            parts.append(f"_{len(stage.track_ids)} tracks x {len(stage.det_indices)} detections: nothing to assign_\n")
            continue
        chosen = set(zip(stage.matched_track_ids.tolist(), stage.matched_det_indices.tolist()))
        header = "| track \\ det | " + " | ".join(f"d{int(d)}" for d in stage.det_indices) + " |"
        rule = "|---|" + "---|" * len(stage.det_indices)
        rows = [header, rule]
        dets = stage.det_indices.tolist()
        for tid, costs, allowed in zip(stage.track_ids.tolist(), stage.cost.tolist(), stage.allowed.tolist()):
            cells = []
            for det, cost, ok in zip(dets, costs, allowed):
                value = f"{cost:.2f}"
                if (tid, det) in chosen:
                    cells.append(f"**{value} ✓**")
                elif not ok:
                    cells.append(f"~~{value}~~")
                else:
                    cells.append(value)
            rows.append(f"| #{tid} | " + " | ".join(cells) + " |")
        parts.append("\n".join(rows) + "\n")
    if len(record.births):
        parts.append("Births: " + ", ".join(f"#{i} from d{d}" if d >= 0 else f"#{i}" for i, d in zip(record.births, record.birth_det_indices)))
    if record.deaths:
        parts.append("Deaths: " + ", ".join(f"#{d.track_id} ({d.reason})" for d in record.deaths))
    return "\n".join(parts)
