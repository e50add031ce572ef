"""Track colours: one stable colour per id."""

from __future__ import annotations

#: Twenty well-separated colours; consecutive ids never share one.
_PALETTE = (
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (220, 190, 255),
    (170, 110, 40), (255, 250, 200), (128, 0, 0), (170, 255, 195), (128, 128, 0), (255, 215, 180),
    (0, 0, 128), (128, 128, 128),
)


def track_colour(track_id: int) -> tuple[int, int, int]:
    """A stable colour per id: ids differing by less than 20 never share a colour."""
    return _PALETTE[int(track_id) % len(_PALETTE)]
