"""A lane's events against ground truth in its recording: WARN lines and structured rows, running counters,
fading markers above the people, the "Why" text of the events on screen, and the lane's run facts."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import rerun as rr

from tracker import StepRecord

from ..camera import PinholeCamera
from ..events import Event, EventDetector
from ..sources.frames import Frame
from . import layout as L
from .lane_log import LaneLog
from .markers import label_positions, person_marks, why_markdown
from .track_life import TRACKS, TrackLives, link_tracks

#: the fields of an event row in ``events/list`` (plus the tracker's name)
EVENT_FIELDS = ("kind", "gt_id", "track", "old_track", "other_gt", "cause", "u", "v")


class _MarkerLayout(NamedTuple):
    """The markers of the events on screen, laid out once for as long as those events stay."""

    events: list[Event]  #: each person's most telling event (it gives the marker's colour and age)
    labels: list[str]
    points: np.ndarray  #: (K, 2) label positions in the image
    with_depth: np.ndarray  #: (K,) which markers have a 3D place ...
    points_3d: np.ndarray  #: ... and those places, camera metres


def _same_events(a: list[Event], b: list[Event]) -> bool:
    """Whether two lists hold the very same event objects in the same order (the events on screen have not changed)."""
    return len(a) == len(b) and all(x is y for x, y in zip(a, b))


class EventLayer:
    """Events of one lane's analysis (its own, or the pipeline's fed before each frame: ``start``)."""

    def __init__(self, out: LaneLog, tracker: str, camera: PinholeCamera, lives: TrackLives) -> None:
        self.out, self.tracker, self.camera, self.lives = out, tracker, camera, lives
        self.options, self.info = out.file.options, out.file.info
        self.analysis = EventDetector()  # replaced by the pipeline's (``start``); its own only when fed directly
        self._fed_analysis = False
        self._facts_logged: bool | None = None  #: run facts logged yet (None), and whether they said there was ground truth
        self._counts = dict.fromkeys(L.EVENT_COUNTERS, 0)
        self.recent: list[Event] = []  #: events of the last ``marker_frames`` frames, fragmentations included
        self._markers_shown = False
        self._last_why = ""  #: the "Why" text last stored
        self._laid_out: list[Event] = []  #: the events on screen when the markers were last laid out ...
        self._layout = _MarkerLayout([], [], np.empty((0, 2)), np.zeros(0, bool), np.empty((0, 3)))  #: ... and where they went

    def start(self, analysis: EventDetector) -> None:
        self.analysis, self._fed_analysis = analysis, True

    def on_frame(self, frame: Frame, desc: np.ndarray, record: StepRecord) -> None:
        """Events against ground truth: WARN lines, structured rows, fading markers and counters."""
        out = self.out
        new = self.analysis.latest if self._fed_analysis else self.analysis.update(frame, desc, record)
        if new:
            out.add(L.EVENTS, rr.TextLog, len(new), text=[e.line() for e in new], level=["WARN"] * len(new))
            out.add(L.EVENT_LIST, rr.AnyValues, len(new), **{k: [getattr(e, k) for e in new] for k in EVENT_FIELDS}, tracker=[self.tracker] * len(new))
        for e in new:
            if e.kind in self._counts:
                self._counts[e.kind] += 1
            for t in {e.track, e.old_track}:
                self.lives.note(t, e.frame, e.line().split(": ", 1)[1])
        if frame.truth is not None:
            for name, n in self._counts.items():
                out.add(f"{L.EVENT_STATS}/{name}", rr.Scalars, 1, scalars=np.array([float(n)]))
        # Markers fade out over a few frames so a user stepping through sees where it happened.
        fade = self.options.marker_frames
        self.recent = [e for e in self.recent if frame.index - e.frame < fade] + list(new)
        if self.recent or self._markers_shown:  # once they are gone, one empty row clears them
            self._markers_shown = bool(self.recent)
            if not _same_events(self.recent, self._laid_out):  # the text and the labels' places change with the events only
                self._laid_out = self.recent  # (a new list each frame, never changed in place)
                self._layout = self._lay_out()
                why = link_tracks(why_markdown(self.recent), out.path(TRACKS))  # each #id opens its track's life
                if why != self._last_why:  # the viewer shows the last one until the events on screen change
                    self._last_why = why
                    out.add(L.EVENT_NOW, rr.TextDocument, 1, text=[why], media_type=["text/markdown"])
            self._log_markers(frame.index)

    def _lay_out(self) -> _MarkerLayout:
        """Where the markers of the events on screen go: one per person, labels kept apart, 3D where there is depth."""
        marks = person_marks([e for e in self.recent if e.kind != "fragmentation"])  # fragmentations get no marker
        labels = [label for _, label in marks]
        pts = label_positions(np.array([[e.u, e.v] for e, _ in marks]).reshape(-1, 2), labels, self.camera.width)
        with_depth = np.array([np.isfinite(e.depth) for e, _ in marks], bool)
        m = [e for (e, _), ok in zip(marks, with_depth) if ok]
        p3 = self.camera.backproject(np.array([e.u for e in m]), np.array([e.v for e in m]), np.array([e.depth for e in m])).reshape(-1, 3)
        return _MarkerLayout([e for e, _ in marks], labels, pts, with_depth, p3)

    def _log_markers(self, now: int) -> None:
        """One marker per person above the head, naming every event of theirs on screen, fading with its age."""
        fade, lay = self.options.marker_frames, self._layout
        colours = np.array(
            [(*L.MARKER_COLOURS.get(e.kind, (255, 255, 255)), int(255 * (1 - (now - e.frame) / fade))) for e in lay.events], np.uint8
        ).reshape(-1, 4)
        self.out.add(L.MARKERS_2D, rr.Points2D, len(lay.points), positions=lay.points, colors=colours, labels=lay.labels)
        n3 = len(lay.points_3d)
        self.out.add(L.MARKERS_3D, rr.Points3D, n3, positions=lay.points_3d, colors=colours[lay.with_depth] if n3 else colours[:0],
                     labels=[lab for lab, ok in zip(lay.labels, lay.with_depth) if ok])

    def mark_avoided(self, switches: list[tuple[Event, list[str]]]) -> None:
        """Mark this lane's ID switches that other trackers avoided, at the frames they happened (the buffer sent first)."""
        self.out.cols.flush()
        for e, others in switches:
            text = f"frame {e.frame}: ID switch of gt {e.gt_id} (#{e.old_track} -> #{e.track}) that {', '.join(others)} avoided"
            self.out.log_at(e.frame, L.EVENTS, rr.TextLog(text, level="WARN"))
            self.out.log_at(e.frame, L.EVENT_COMPARE, rr.AnyValues(kind="switch_avoided_by_other", gt_id=e.gt_id, track=e.track, old_track=e.old_track, other_gt=-1, cause=f"avoided by {', '.join(others)}", tracker=self.tracker))

    def log_run_facts(self) -> None:
        """The lane's facts (static): its tracker, how many frames had ground truth, the sequence and its frame rate."""
        self.out.log(L.RUN_FACTS, rr.AnyValues(tracker=self.tracker, frames_with_truth=self.analysis.frames_with_truth,
                                               first_frame=self.info.first_frame, sequence=self.info.name, fps=float(self.info.fps)), static=True)

    def log_run_facts_early(self) -> None:
        """The lane's facts go in at its first frame (and again once ground truth first shows), updated at the end:
        a reader of a recording cut off mid-run (a killed run, a full disk) still finds its lanes and events."""
        truth = self.analysis.frames_with_truth > 0
        if self._facts_logged is None or (truth and not self._facts_logged):
            self.log_run_facts()
            self._facts_logged = truth
