"""The tracker's one error for its caller's mistakes: a setting out of range or detections that are not boxes."""

from __future__ import annotations


class TrackerInputError(ValueError):
    """A bad setting or bad detections, named in one line (the tool around the tracker shows it as the user's mistake)."""
