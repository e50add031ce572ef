"""Each track's whole life as the tracker's records tell it: one Markdown document per track.

Born (from which detection), confirmed, matched by which stage or coasting, found again, the events
it was part of, and how it ended, each with its frames — so that "when did this one go wrong?" has
an answer in one place. The "Why" view links the first ``#id`` of each track it names to its document.
"""

from __future__ import annotations

import re

from tracker import StepRecord

#: where the tracks' documents live (under the lane's folder in comparison runs): one entity whose ``life``
#: component holds one document per track, instance ``k`` for track ``#k`` (an entity per track cost a chunk
#: each, a tenth of PETS09's recording)
TRACKS = "tracks"
#: documents are kept for track ids up to this (a results file's ids can be anything)
MAX_DOCUMENTED_ID = 100_000
_ID = re.compile(r"#(\d+)")


class TrackLives:
    """Gathers every track's life frame by frame; ``markdown(id)`` writes it out."""

    def __init__(self) -> None:
        self._spans: dict[int, list[list]] = {}  #: id -> [first frame, last frame, state] runs, oldest first
        self._born: dict[int, tuple[int, int]] = {}  #: id -> (frame, detection)
        self._confirmed: dict[int, int] = {}
        self._notes: dict[int, list[tuple[int, str]]] = {}  #: id -> (frame, line): re-updates, events
        self._end: dict[int, tuple[int, str]] = {}  #: id -> (frame, how it ended)

    @property
    def ids(self) -> list[int]:
        return sorted(set(self._born) | set(self._spans))

    def documents(self) -> list[str]:
        """Every track's document at its id's position (instance ``k`` is track ``#k``; ids never used are empty)."""
        ids = [i for i in self.ids if 0 <= i <= MAX_DOCUMENTED_ID]
        docs = [""] * (max(ids, default=-1) + 1)
        for i in ids:
            docs[i] = self.markdown(i)
        return docs

    def add(self, record: StepRecord) -> None:
        """One frame's decisions."""
        f = record.frame
        names = [st.name for st in record.stages]
        for tid, det in zip(record.births.tolist(), record.birth_det_indices.tolist()):
            self._born[tid] = (f, det)
        for tid in record.confirmations.tolist():
            self._confirmed.setdefault(tid, f)
        stage = {t: s for t, s in zip(record.matched_track_ids.tolist(), record.matched_stage.tolist())}
        for tid in record.predicted_ids.tolist():
            s = stage.get(tid)
            self._extend(tid, f, "coasting" if s is None else f"matched by {names[s]}" if names else "matched")
        for tid in record.reupdated_ids.tolist():
            self.note(tid, f, "found again; re-filtered through the gap")
        for d in record.deaths:
            self._end[d.track_id] = (f, f"frame {f}: ended (its last row was frame {f - 1})" if d.reason == "last_row"
                                     else f"frame {f}: deleted ({d.reason.replace('_', ' ')}, age {d.age}, {d.hits} hits)")

    def note(self, track: int, frame: int, line: str) -> None:
        """Something that happened to ``track`` at ``frame`` (an event found against the ground truth)."""
        if track >= 0:
            self._notes.setdefault(track, []).append((frame, line))

    def _extend(self, tid: int, frame: int, state: str) -> None:
        runs = self._spans.setdefault(tid, [])
        if runs and runs[-1][2] == state and runs[-1][1] == frame - 1:
            runs[-1][1] = frame
        else:
            runs.append([frame, frame, state])

    def markdown(self, tid: int) -> str:
        """The track's life in the order it happened."""
        items: list[tuple[int, int, str]] = []  # (frame, order within the frame, line)
        if tid in self._born:
            f, det = self._born[tid]
            items.append((f, 0, f"frame {f}: born" + (f" from detection d{det}" if det >= 0 else "")))
        if tid in self._confirmed:
            items.append((self._confirmed[tid], 1, f"frame {self._confirmed[tid]}: confirmed (first reported)"))
        items += [(a, 2, f"frames {a}–{b}: {state}" if b > a else f"frame {a}: {state}") for a, b, state in self._spans.get(tid, [])]
        items += [(f, 3, f"frame {f}: {line}") for f, line in self._notes.get(tid, [])]
        end = self._end.get(tid)
        items.append((end[0], 4, end[1]) if end else (10**9, 4, "alive at the end of the run"))
        return "\n".join([f"# Track #{tid}", ""] + [f"- {line}" for _, _, line in sorted(items)])


def link_tracks(markdown: str, folder: str) -> str:
    """The first ``#id`` of each track in ``markdown`` as a link to its document, instance ``id`` of ``folder`` (a
    click selects it); once per track, as the "Why" text is stored again every frame its events are on screen."""
    seen: set[str] = set()

    def link(m: re.Match) -> str:
        tid = m.group(1)
        if tid in seen:
            return m.group(0)
        seen.add(tid)
        return f"[#{tid}](recording://{folder}[#{tid}])"

    return _ID.sub(link, markdown)
