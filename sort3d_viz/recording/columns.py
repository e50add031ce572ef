"""Per-frame entities gathered over a batch of frames and sent as columns, one call per entity.

A Rerun log call costs far more than the data it carries; sending ``series_batch`` frames of an
entity at once (``send_columns`` with one partition per frame) cuts the calls ~50-fold. Styling
that never changes (radii, label visibility) is logged once as static data. The pipeline always
closes its sinks, so an interrupted run still flushes what it buffered.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr


@dataclass
class _Entity:
    archetype: Any
    frames: list[int] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    components: dict[str, list[Any]] = field(default_factory=dict)


class ColumnBuffer:
    """Rows of ``archetype`` components per entity and frame, flushed with ``send_columns``."""

    def __init__(self, rec: rr.RecordingStream, first_frame: int, fps: float) -> None:
        self.rec, self.first_frame, self.fps = rec, first_frame, fps
        self._entities: dict[str, _Entity] = {}

    def add(self, frame: int, path: str, archetype: Any, n: int, **components: Any) -> None:
        """One frame's ``n`` instances; each component is a sequence of ``n`` values (or an (n, k) array)."""
        e = self._entities.setdefault(path, _Entity(archetype))
        e.frames.append(frame)
        e.lengths.append(n)
        for name, values in components.items():
            e.components.setdefault(name, []).append(values)

    def flush(self) -> None:
        for path, e in self._entities.items():
            if not e.frames:
                continue
            cols = {}
            for name, chunks in e.components.items():
                if chunks and isinstance(chunks[0], np.ndarray):
                    cols[name] = np.concatenate(chunks)
                else:
                    cols[name] = [v for chunk in chunks for v in chunk]
            frames = np.array(e.frames)
            self.rec.send_columns(
                path,
                indexes=[rr.TimeColumn("frame", sequence=frames), rr.TimeColumn("time", duration=(frames - self.first_frame) / self.fps)],
                columns=e.archetype.columns(**cols).partition(e.lengths),
            )
        self._entities = {}


def colours_array(colours: list[tuple[int, int, int]]) -> np.ndarray:
    return np.array(colours, np.uint8).reshape(-1, 3)


def xyxy(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[x1, y1, x2, y2]`` -> (centres, half sizes)."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    return (b[:, :2] + b[:, 2:]) / 2.0, (b[:, 2:] - b[:, :2]) / 2.0
