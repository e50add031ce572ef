"""What changed between two runs: the ID switches and fragmentations that appear or disappear.

Events are read back from the recordings (``events/list``, one lane each) and matched by kind,
person and frame: an event both runs have at the same frame for the same person is unchanged;
the others have appeared (only in B) or disappeared (only in A). That matching is one to one,
so B's count minus A's is exactly the appeared minus the disappeared, kind by kind. Each change
carries its own cause and what the other run did with that person nearby (``window`` frames), so
a user sees both sides of a change after turning one setting.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from .events import Event

#: the event kinds a diff compares (TrackEval's IDSW and Frag)
DIFF_KINDS = ("id_switch", "fragmentation")
#: what the other run did with the person: these kinds are shown as context
_CONTEXT_KINDS = ("id_switch", "lost", "recovered", "fragmentation")
_CONTEXT_EVENTS = 2  #: at most this many of them, the nearest


def event_line(row: dict[str, Any]) -> str:
    """The event's own line, as the recording's log and ``events`` print it."""
    return Event.from_row(row).line()


@dataclass(frozen=True)
class Change:
    """One event in one run only: ``appeared`` (in B) or ``disappeared`` (in A)."""

    change: str
    kind: str
    gt_id: int
    frame: int
    event: dict[str, Any]  #: the event row of the run that has it
    #: the other run's events for the same person within the window (what it did instead)
    other: tuple[dict[str, Any], ...] = ()

    def line(self) -> str:
        """``only in B: <the event's line>``."""
        return f"{'only in B' if self.change == 'appeared' else 'only in A'}: {event_line(self.event)}"

    def other_line(self) -> str:
        """What the other run did with this person nearby, in one line."""
        side = "A" if self.change == "appeared" else "B"
        if not self.other:
            return f"{side}: nothing for gt {self.gt_id} within the window"
        return f"{side}: " + "; ".join(event_line(o) for o in self.other)

    def as_dict(self) -> dict[str, Any]:
        return {"change": self.change, "kind": self.kind, "gt_id": self.gt_id, "frame": self.frame, "event": self.event, "other": list(self.other)}


@dataclass
class RunDiff:
    """The changes between run A and run B, with each run's counts."""

    label_a: str
    label_b: str
    counts_a: dict[str, int]
    counts_b: dict[str, int]
    changes: list[Change] = field(default_factory=list)
    unchanged: dict[str, int] = field(default_factory=dict)

    def of(self, change: str, kind: str) -> list[Change]:
        return [c for c in self.changes if c.change == change and c.kind == kind]

    def table(self) -> str:
        """The counts and the accounting, as a Markdown table."""
        lines = [f"A = {self.label_a}", f"B = {self.label_b}", "",
                 "| kind | A | B | B - A | only in B | only in A | both |", "|---|---|---|---|---|---|---|"]
        for k in DIFF_KINDS:
            a, b = self.counts_a.get(k, 0), self.counts_b.get(k, 0)
            lines.append(f"| {k.replace('_', ' ')} | {a} | {b} | {b - a:+d} | {len(self.of('appeared', k))} | {len(self.of('disappeared', k))} | {self.unchanged.get(k, 0)} |")
        return "\n".join(lines)


def diff_events(rows_a: Sequence[dict[str, Any]], rows_b: Sequence[dict[str, Any]], label_a: str = "A", label_b: str = "B",
                window: int = 10) -> RunDiff:
    """Match two runs' events by kind, person and frame; see the module docstring."""
    def keyed(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, int, int], dict[str, Any]]:
        return {(r["kind"], int(r["gt_id"]), int(r["frame"])): r for r in rows if r.get("kind") in DIFF_KINDS}

    ka, kb = keyed(rows_a), keyed(rows_b)
    out = RunDiff(label_a, label_b, _counts(rows_a), _counts(rows_b))
    for k in DIFF_KINDS:
        out.unchanged[k] = sum(1 for key in ka if key[0] == k and key in kb)

    def nearby(rows: Sequence[dict[str, Any]], gt: int, frame: int) -> tuple[dict[str, Any], ...]:
        """The other run's nearest events for the person (at most ``_CONTEXT_EVENTS``), in frame order."""
        near = [r for r in rows if r.get("kind") in _CONTEXT_KINDS and int(r["gt_id"]) == gt and abs(int(r["frame"]) - frame) <= window]
        near = sorted(near, key=lambda r: (abs(int(r["frame"]) - frame), _CONTEXT_KINDS.index(r["kind"])))[:_CONTEXT_EVENTS]
        return tuple(sorted(near, key=lambda r: int(r["frame"])))

    for key, row in kb.items():
        if key not in ka:
            out.changes.append(Change("appeared", key[0], key[1], key[2], row, nearby(rows_a, key[1], key[2])))
    for key, row in ka.items():
        if key not in kb:
            out.changes.append(Change("disappeared", key[0], key[1], key[2], row, nearby(rows_b, key[1], key[2])))
    out.changes.sort(key=lambda c: (c.frame, c.gt_id, c.kind, c.change))
    return out


def _counts(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
    return {k: sum(1 for r in rows if r.get("kind") == k) for k in DIFF_KINDS}
