"""The one test sink: hands every frame's record to a function, so tests see what was decided."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sort3d_viz.sink import Sink


class CallSink(Sink):
    """A pipeline sink that calls ``fn(frame, descriptors, record)`` per frame and remembers how the run ended."""

    def __init__(self, fn: Callable[[Any, Any, Any], None]) -> None:
        self.fn = fn
        self.outcome: str | None = None

    def on_frame(self, frame, descriptors, record) -> None:
        self.fn(frame, descriptors, record)

    def close(self, outcome: str = "done") -> None:
        self.outcome = outcome
