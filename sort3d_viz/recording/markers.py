"""Event markers and the "Why" text: one marker per person, labels kept apart, whole causes."""

from __future__ import annotations

import numpy as np

from ..events import Event
from . import layout as L


def why_markdown(events: list[Event]) -> str:
    """The events whose markers are on screen, newest first, each with its whole cause (the same text for as
    long as the same events are on screen, so it is stored only when they change)."""
    if not events:
        return "_No event on screen._"
    lines = ["**Events on screen**, newest first:", ""]
    lines += ["- **{}**: {}".format(*e.line().split(": ", 1)) for e in sorted(events, key=lambda e: -e.frame)]
    return "\n".join(lines)


def person_marks(events: list[Event]) -> list[tuple[Event, str]]:
    """One marker per person: named by their most telling event on screen (the order of
    ``layout.MARKER_COLOURS``, newest first among equals), ``+k`` when k other kinds happened too."""
    rank = {kind: k for k, kind in enumerate(L.MARKER_COLOURS)}
    by_gt: dict[int, list[Event]] = {}
    for e in events:
        by_gt.setdefault(e.gt_id, []).append(e)
    marks = []
    for es in by_gt.values():
        top = min(es, key=lambda e: (rank[e.kind], -e.frame))
        more = len({e.kind for e in es}) - 1
        marks.append((top, f"{top.kind.replace('_', ' ')} gt {top.gt_id}" + (f" +{more}" if more else "")))
    return marks


def label_positions(points: np.ndarray, labels: list[str], image_width: float) -> np.ndarray:
    """Marker points lifted above the head and, where two labels would overlap, stacked upwards.

    Label sizes are guessed in image pixels for an image shown about 500 screen pixels wide.
    """
    char_px, line_px = image_width / 60.0, image_width / 28.0
    out = points.astype(float).copy()
    out[:, 1] -= line_px / 2
    us, vs = out[:, 0].tolist(), out[:, 1].tolist()  # (Python floats: the loop below is over a few dozen labels)
    placed: list[tuple[float, float, float]] = []  # centre u, v and half width of each label so far
    for i in np.argsort(-out[:, 1], kind="stable").tolist():  # lowest first; later ones move up past them
        half, u_i, v_i = char_px * len(labels[i]) / 2, us[i], vs[i]
        for _ in range(len(placed) + 1):  # each move goes strictly up, past one placed label
            clash = [v for u, v, h in placed if abs(u_i - u) < half + h and v - line_px < v_i - 1e-6 and v_i < v + line_px]
            if not clash:
                break
            v_i = min(clash) - line_px
        out[i, 1] = v_i
        placed.append((u_i, v_i, half))
    return out
