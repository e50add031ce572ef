"""Why identities are lost: ID switches, fragmentations, lost and recovered people, occlusions.

Tracks are matched to ground truth every frame as CLEAR-MOT does (``IdentityMatcher``); the
bookkeeping per person then yields events, and each ID switch gets its likely cause from the
tracker's own record of that frame: who hid the person, how long the detector missed them,
whether the old track was gated out or lost the assignment to another track (both costs).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from tracker.boxes import IMAGE_BOX
from tracker import StepRecord
from tracker.costs import iou_2d

from .clear_mot import IdentityMatcher, distractor_tracks
from .sources.frames import Frame
from .sources.results import as_written

EVENT_KINDS = ("id_switch", "fragmentation", "lost", "recovered", "occlusion", "switch_avoided_by_other")
#: a person overlapping another by this much of the smaller box counts as occluded
OCCLUSION_OVERLAP = 0.3
#: how far back occluders are remembered when explaining a switch
MEMORY_FRAMES = 60


def frames(n: int) -> str:
    """``"1 frame"``, ``"3 frames"``."""
    return f"{n} frame" if n == 1 else f"{n} frames"


@dataclass(frozen=True)
class Event:
    frame: int
    kind: str  #: one of EVENT_KINDS
    gt_id: int
    track: int = -1  #: the track involved (the new one for a switch)
    old_track: int = -1  #: the previous track of an ID switch or a recovery
    other_gt: int = -1  #: the occluder, for occlusion events
    cause: str = ""
    u: float = float("nan")  #: image point to mark
    v: float = float("nan")
    depth: float = float("nan")  #: metres, when known

    @classmethod
    def from_row(cls, row: dict) -> Event:
        """An event read back from a recording's ``events/list`` row (see ``recording.readback.event_rows``)."""
        return cls(**{k: row[k] for k in ("frame", "kind", "gt_id", "track", "old_track", "other_gt", "cause", "u", "v") if row.get(k) is not None})

    def line(self) -> str:
        """One readable line: frame, kind, who, and why."""
        return self._line

    @cached_property
    def _line(self) -> str:
        """``line``, formatted once (a recording asks for it every frame the event's marker is on screen)."""
        who = f"gt {self.gt_id}"
        if self.kind == "id_switch":
            who += f": track #{self.old_track} -> #{self.track}"
        elif self.kind == "occlusion":
            who += f" behind gt {self.other_gt}"
        elif self.track >= 0:
            who += f", track #{self.track}"
        return f"frame {self.frame}: {self.kind.replace('_', ' ')} {who}" + (f" ({self.cause})" if self.cause else "")


@dataclass
class _Person:
    last_track: int = -1
    matched_prev: bool = False
    ever_matched: bool = False
    untracked_since: int = -1
    miss_run: int = 0  #: consecutive frames without a matching detection, now
    longest_miss: int = 0  #: longest such run since the person was last tracked
    occluders: dict[int, int] = field(default_factory=dict)  # occluder gt -> last frame seen in front


def _iou(person: np.ndarray, descriptor_box: np.ndarray) -> float:
    """IoU of a person's ``[x1, y1, x2, y2]`` with a track's descriptor box ``[x1, y1, z1, x2, y2, z2]``."""
    return float(iou_2d(person[None], descriptor_box[None, IMAGE_BOX])[0, 0])


def _overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over the smaller box, (N, M)."""
    x1 = np.maximum(a[:, None, 0], b[None, :, 0])
    y1 = np.maximum(a[:, None, 1], b[None, :, 1])
    x2 = np.minimum(a[:, None, 2], b[None, :, 2])
    y2 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.maximum(0, x2 - x1) * np.maximum(0, y2 - y1)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(np.minimum(area_a[:, None], area_b[None, :]), 1e-9)


class EventDetector:
    """One lane's analysis against ground truth: turns (frame, descriptors, record) into events.

    The pipeline runs one per lane (``run_lanes``); the recording draws what it found
    (``latest``), and the run summary and the comparison of lanes read it. Nothing else matches
    tracks to people, so every count of switches and fragmentations is this one.
    """

    def __init__(self, exact_boxes: bool = False) -> None:
        #: the lane's boxes are already a file's numbers (a results lane): match them as they are,
        #: not rounded as our results files write them
        self.exact_boxes = exact_boxes
        self.matcher = IdentityMatcher()
        self.first_seen: dict[int, int] = {}  # track -> first frame it was reported
        self.last_seen: dict[int, int] = {}  # track -> last frame it was reported
        self.people: dict[int, _Person] = {}
        self.deaths: dict[int, tuple[int, str]] = {}  # track -> (frame, reason)
        self.occluding: set[tuple[int, int]] = set()  # (behind, in front) pairs overlapping now
        self.events: list[Event] = []
        self.latest: list[Event] = []  #: the events of the last frame fed
        self.frames_with_truth = 0

    @property
    def id_switches(self) -> int | None:
        """ID switches so far (TrackEval's IDSW), None when no frame had ground truth."""
        return len(self.matcher.switches) if self.frames_with_truth else None

    @property
    def fragmentations(self) -> int | None:
        """Fragmentations so far (TrackEval's Frag), None when no frame had ground truth."""
        return len(self.matcher.fragmentations) if self.frames_with_truth else None

    def update(self, frame: Frame, desc: np.ndarray, record: StepRecord) -> list[Event]:
        self.latest = self._update(frame, desc, record)
        return self.latest

    def _update(self, frame: Frame, desc: np.ndarray, record: StepRecord) -> list[Event]:
        for d in record.deaths:
            self.deaths[d.track_id] = (record.frame, d.reason)
        for t in record.output_ids.tolist():
            self.first_seen.setdefault(t, record.frame)
            self.last_seen[t] = record.frame
        truth = frame.truth
        if truth is None:
            return []
        self.frames_with_truth += 1
        k = frame.index
        boxes = truth.boxes.reshape(-1, 4)
        depth = truth.centres_cam[:, 2] if truth.centres_cam is not None and len(truth.centres_cam) == len(boxes) else None
        out: list[Event] = []
        out += self._occlusions(k, truth.ids, boxes, depth)
        detected = np.zeros(len(boxes), bool)
        if len(desc) and len(boxes):
            detected = iou_2d(boxes, desc[:, IMAGE_BOX]).max(axis=1) >= 0.5
        tracked = record.output_boxes[:, IMAGE_BOX]
        tracked = tracked if self.exact_boxes else as_written(tracked)
        track_ids = record.output_ids
        if truth.annotated_boxes is not None and truth.annotated_distractor is not None:  # TrackEval's MOT17 preprocessing
            keep = ~distractor_tracks(tracked, truth.annotated_boxes, truth.annotated_distractor)
            tracked, track_ids = tracked[keep], track_ids[keep]
        fm = self.matcher.update(k, truth.ids, boxes, track_ids, tracked)
        fragmented = set(fm.fragmented)
        matched = dict(zip(fm.gt_ids.tolist(), fm.track_ids.tolist()))
        switches = {s.gt_id: s for s in fm.switches}
        for i, g in enumerate(truth.ids.tolist()):
            p = self.people.setdefault(g, _Person())
            p.miss_run = 0 if detected[i] else p.miss_run + 1
            p.longest_miss = max(p.longest_miss, p.miss_run)
            if g not in matched and not p.matched_prev:
                continue  # still untracked: nothing can happen to this person this frame
            mark = dict(u=float((boxes[i, 0] + boxes[i, 2]) / 2), v=float(boxes[i, 1]), depth=float(depth[i]) if depth is not None else float("nan"))
            if g in matched:
                t = matched[g]
                if g in switches:
                    cause = self._cause(k, g, p, switches[g].old_track, t, record, boxes[i])
                    out.append(Event(k, "id_switch", g, t, switches[g].old_track, cause=cause, **mark))
                elif p.ever_matched and not p.matched_prev:
                    gap = k - p.untracked_since
                    out.append(Event(k, "recovered", g, t, p.last_track, cause=f"untracked for {frames(gap)}", **mark))
                if g in fragmented:  # TrackEval's rule (see clear_mot): a tracked stretch after an earlier one
                    broken = k - p.untracked_since if p.untracked_since >= 0 and not p.matched_prev else 0
                    why = f"trajectory broken for {frames(broken)}" if broken else "a frame without this person or without tracks broke the trajectory"
                    out.append(Event(k, "fragmentation", g, t, p.last_track, cause=why, **mark))
                p.last_track, p.matched_prev, p.ever_matched, p.longest_miss = t, True, True, 0
            else:
                if p.matched_prev:
                    p.untracked_since = k
                    why = self._occluded_by(g, k) or ("not detected" if not detected[i] else "detected but not reported")
                    out.append(Event(k, "lost", g, p.last_track, cause=why, **mark))
                p.matched_prev = False
        self.events += out
        return out

    def _occlusions(self, k: int, ids: np.ndarray, boxes: np.ndarray, depth: np.ndarray | None) -> list[Event]:
        out = []
        now: set[tuple[int, int]] = set()
        if len(boxes) > 1:
            ov = _overlap(boxes, boxes)
            for a, b in zip(*np.nonzero(np.triu(ov >= OCCLUSION_OVERLAP, 1))):  # pairs a < b
                # The nearer person is in front: smaller depth, or feet lower in the image.
                a_front = depth[a] < depth[b] if depth is not None else boxes[a, 3] > boxes[b, 3]
                front, back = (a, b) if a_front else (b, a)
                pair = (int(ids[back]), int(ids[front]))
                now.add(pair)
                self.people.setdefault(pair[0], _Person()).occluders[pair[1]] = k
                if pair not in self.occluding:
                    order = f"{depth[back]:.1f} m behind {depth[front]:.1f} m" if depth is not None else "feet higher in the image"
                    out.append(Event(k, "occlusion", pair[0], other_gt=pair[1], cause=order,
                                     u=float((boxes[back, 0] + boxes[back, 2]) / 2), v=float(boxes[back, 1]),
                                     depth=float(depth[back]) if depth is not None else float("nan")))
        self.occluding = now
        return out

    def _occluded_by(self, g: int, k: int) -> str:
        recent = [o for o, f in self.people[g].occluders.items() if k - f <= MEMORY_FRAMES]
        return f"occluded by gt {', gt '.join(map(str, sorted(recent)))}" if recent else ""

    def _cause(self, k: int, g: int, p: _Person, old: int, new: int, record: StepRecord, person_box: np.ndarray) -> str:
        """The likely reason the person moved from track ``old`` to track ``new``."""
        parts = []
        occ = self._occluded_by(g, k)
        if occ:
            parts.append(occ)
        if p.longest_miss > 0:
            parts.append(f"missed by the detector for {frames(p.longest_miss)}")
        det = record.detection_of(new)
        if not record.stages:  # a lane that tells only what it reported (a results file, a peer)
            parts += self._reported_cause(k, g, old, new, record, person_box)
        elif old not in record.predicted_ids.tolist():
            died = self.deaths.get(old)
            parts.append(f"old track #{old} was deleted at frame {died[0]} ({died[1]})" if died else f"old track #{old} no longer exists")
        elif det is not None:
            parts.append(self._assignment(record, old, new, det))
        else:
            parts.append(f"new track #{new} was reported while #{old} still existed")
        return "; ".join(parts)

    def _reported_cause(self, k: int, g: int, old: int, new: int, record: StepRecord, person_box: np.ndarray) -> list[str]:
        """What the reported boxes alone tell of a switch: where the old id went and where the new one came from."""
        parts = []
        out = record.output_ids.tolist()
        if old in out:
            iou = _iou(person_box, record.output_boxes[out.index(old)])
            parts.append(f"#{old}'s box drifted off the person (IoU {iou:.2f} with gt {g})")
        elif old in record.predicted_ids.tolist():  # a peer that shows its predictions
            iou = _iou(person_box, record.predicted_boxes[record.predicted_ids.tolist().index(old)])
            parts.append(f"old track #{old} was predicted (IoU {iou:.2f} with gt {g}) but not reported")
        elif old in self.deaths:
            parts.append(f"old track #{old} ended at frame {self.last_seen.get(old, self.deaths[old][0] - 1)}")
        else:
            parts.append(f"old track #{old} was last reported at frame {self.last_seen[old]}" if old in self.last_seen else f"old track #{old} is not reported")
        first = self.first_seen.get(new, k)
        det = record.detection_of(new)
        on = f" on d{det}" if det is not None else ""
        parts.append(f"new id #{new} began at frame {k}{on}" if first == k else f"#{new} (reported since frame {first}) took the person{on}")
        return parts

    @staticmethod
    def _assignment(record: StepRecord, old: int, new: int, det: int) -> str:
        """Gate or assignment: how detection ``det`` ended with ``new`` rather than ``old``."""
        new_cost = None
        for st in record.stages:
            rows, cols = st.track_ids.tolist(), st.det_indices.tolist()
            if det not in cols:
                continue
            c = cols.index(det)
            if new in st.matched_track_ids.tolist() and new in rows:
                new_cost = st.cost[rows.index(new), c]
            if old in rows:
                r = rows.index(old)
                cost = st.cost[r, c]
                if not st.allowed[r, c]:
                    return f"#{old} was rejected by the gate for d{det} in stage {st.name} (cost {cost:.2f}, gate {st.gate})"
                if new_cost is not None:
                    return f"lost the assignment of d{det} in stage {st.name}: #{new} cost {new_cost:.2f}, #{old} cost {cost:.2f}"
                return f"d{det} was open to #{old} (cost {cost:.2f}) in stage {st.name} but went to #{new}"
        if new in record.births.tolist():
            return f"d{det} started new track #{new}: #{old} was never offered it"
        first = next((st.name for st in record.stages if new in st.matched_track_ids.tolist()), "?")
        return f"d{det} was taken by #{new} in stage {first} before #{old} was considered"


def avoided_switches(events_by_tracker: dict[str, list[Event]], window: int = 10) -> dict[str, list[tuple[Event, list[str]]]]:
    """For each tracker, its ID switches that the other trackers did not make (same person, +-window frames)."""
    out: dict[str, list[tuple[Event, list[str]]]] = {}
    for name, evs in events_by_tracker.items():
        out[name] = []
        for e in (e for e in evs if e.kind == "id_switch"):
            others = [
                other for other, oevs in events_by_tracker.items()
                if other != name and not any(o.kind == "id_switch" and o.gt_id == e.gt_id and abs(o.frame - e.frame) <= window for o in oevs)
            ]
            if others:
                out[name].append((e, others))
    return out
