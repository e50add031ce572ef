"""Per-frame entities gathered over a batch of frames and sent as columns, one call per entity.

A Rerun log call costs far more than the data it carries; sending ``series_batch`` frames of an
entity at once (``send_columns`` with one partition per frame) cuts the calls ~50-fold. Styling
that never changes (radii, label visibility) is logged once as static data. The pipeline always
closes its sinks, so an interrupted run still flushes what it buffered.

Every chunk sent stays in memory as an entry of the file's footer index (Rerun's RRD manifest) until
the file is closed, so fewer, longer chunks also keep a long run's memory flat: an entity is sent
when it holds ``series_batch`` frames, or sooner once its encoded images pass ``batch_bytes``.

Geometry goes out on a grid (:data:`METRE_STEP` in 3D, :data:`PIXEL_STEP` in 2D): far finer than any view
shows, and coordinates with their low bits zero compress, which pays for the top view and the track histories.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr


#: the grid 3D geometry (camera or world metres) is kept to: about a millimetre
METRE_STEP = 1.0 / 1024.0
#: the grid image geometry (pixels) is kept to: an eighth of a pixel
PIXEL_STEP = 1.0 / 8.0
#: the grid quaternions are kept to (the viewer normalises them): under a tenth of a degree
ROTATION_STEP = 1.0 / 1024.0
#: the components put on the grid: coordinates, extents and rotations (radii, scores and scalars are not)
GEOMETRY = frozenset({"positions", "centers", "half_sizes", "origins", "vectors", "strips", "quaternions"})


def on_grid(values: np.ndarray) -> np.ndarray:
    """Coordinates ``(N, 2)`` (pixels) or ``(N, 3)`` (metres), or quaternions ``(N, 4)``, rounded to the nearest
    :data:`PIXEL_STEP`, :data:`METRE_STEP` or :data:`ROTATION_STEP` (non-finite values stay as they are): 10 % less
    file on dancetrack0073 and 8 % on PETS09."""
    step = {2: PIXEL_STEP, 3: METRE_STEP}.get(values.shape[-1], ROTATION_STEP)
    return np.round(values / step) * step


@dataclass(frozen=True)
class Strips:
    """One frame's line strips as one flat ``(K, 2|3)`` point array and each strip's length.

    Rerun converts a list of strips one strip at a time; these go out as a single Arrow array.
    """

    points: np.ndarray
    lengths: np.ndarray

    @staticmethod
    def segments(starts: np.ndarray, ends: np.ndarray) -> Strips:
        """Two-point strips from ``starts[i]`` to ``ends[i]``."""
        return Strips(np.stack([starts, ends], axis=1).reshape(-1, starts.shape[-1]), np.full(len(starts), 2, np.int32))


def _list_array(values: pa.Array, lengths: np.ndarray, arrow_type: pa.DataType) -> pa.Array:
    """One Arrow list array of consecutive runs of ``values`` with the given ``lengths``."""
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
    return pa.ListArray.from_arrays(pa.array(offsets), values, type=arrow_type)


def _strips_array(chunks: list[Strips]) -> tuple[pa.Array, int]:
    """A batch of frames' strips as Rerun's 2D or 3D line-strip array, and the bytes of the strips it came from."""
    dim = chunks[0].points.shape[1]
    arrow_type = (rr.components.LineStrip2DBatch if dim == 2 else rr.components.LineStrip3DBatch)._ARROW_DATATYPE
    points, lengths = np.concatenate([c.points for c in chunks]), np.concatenate([c.lengths for c in chunks])
    inner = pa.FixedSizeListArray.from_arrays(pa.array(on_grid(points).astype(np.float32).ravel(), pa.float32()), type=arrow_type.value_type)
    return _list_array(inner, lengths, arrow_type), points.nbytes + lengths.nbytes


def _blobs_array(blobs: list[bytes]) -> pa.Array:
    """Encoded images (bytes) as one Arrow ``list<u8>`` array: one join instead of one array per blob."""
    data = pa.array(np.frombuffer(b"".join(blobs), np.uint8), pa.uint8())
    return _list_array(data, np.fromiter(map(len, blobs), np.int64, len(blobs)), rr.components.BlobBatch._ARROW_DATATYPE)


@dataclass
class _Entity:
    archetype: Any
    frames: list[int] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    components: dict[str, list[Any]] = field(default_factory=dict)
    blob_bytes: int = 0  #: bytes of encoded images buffered


class ColumnBuffer:
    """Rows of ``archetype`` components per entity and frame, flushed with ``send_columns``."""

    def __init__(self, rec: rr.RecordingStream, first_frame: int, fps: float, before_send: Callable[[int], None] | None = None) -> None:
        """``before_send(nbytes)`` is called with (about) the bytes of each entity's columns before they go
        out, and may raise to stop them (the recording's disk is full)."""
        self.rec, self.first_frame, self.fps = rec, first_frame, fps
        self.before_send = before_send
        self._entities: dict[str, _Entity] = {}

    def add(self, frame: int, path: str, archetype: Any, n: int, **components: Any) -> None:
        """One frame's ``n`` instances; each component is a sequence of ``n`` values, an (n, k) array or :class:`Strips`."""
        e = self._entities.get(path)
        if e is None:
            e = self._entities[path] = _Entity(archetype, components={name: [] for name in components})
        e.frames.append(frame)
        e.lengths.append(n)
        comps = e.components
        for name, values in components.items():
            comps[name].append(values)
            if name == "blob":
                e.blob_bytes += sum(map(len, values))

    def send(self, path: str, archetype: Any, frames: np.ndarray, lengths: list[int], **components: Any) -> None:
        """One entity's whole span at once (a track's history), as one chunk, now, on the frame timeline alone
        (a plot read frame by frame, at 8 bytes a row less)."""
        e = _Entity(archetype, frames=list(np.asarray(frames).tolist()), lengths=list(lengths),
                    components={name: [values] for name, values in components.items()})
        self._send(path, e, frame_only=True)

    def flush_due(self, frames: int, blob_bytes: int) -> bool:
        """Send the entities holding ``frames`` frames or ``blob_bytes`` of encoded images; True if any went."""
        due = [path for path, e in self._entities.items() if len(e.frames) >= frames or e.blob_bytes >= blob_bytes]
        for path in due:
            self._send(path, self._entities.pop(path))
        return bool(due)

    def flush(self) -> None:
        """Send everything buffered."""
        for path, e in self._entities.items():
            self._send(path, e)
        self._entities = {}

    def _send(self, path: str, e: _Entity, frame_only: bool = False) -> None:
        if not e.frames:
            return
        # The columns, and about how many bytes they carry (what sending them may write): arrays' bytes, label
        # characters, 8 bytes a number, image blobs as they were counted coming in, 64 bytes a frame.
        cols, nbytes = {}, e.blob_bytes + 64 * len(e.frames)
        for name, chunks in e.components.items():
            if chunks and isinstance(chunks[0], Strips):
                cols[name], n = _strips_array(chunks)
            elif chunks and isinstance(chunks[0], np.ndarray):
                cols[name] = np.concatenate(chunks)
                n = cols[name].nbytes
                if name in GEOMETRY and cols[name].dtype.kind == "f" and cols[name].ndim == 2 and cols[name].shape[1] in (2, 3, 4):
                    cols[name] = on_grid(cols[name])
            else:
                flat = [v for chunk in chunks for v in chunk]
                # Byte strings (encoded images) become one binary list array.
                blobs = bool(flat) and all(isinstance(v, bytes) for v in flat)
                cols[name] = _blobs_array(flat) if blobs else flat
                n = 0 if blobs else sum(map(len, flat)) if flat and isinstance(flat[0], str) else 8 * len(flat)
            nbytes += n
        if self.before_send is not None:
            self.before_send(nbytes)  # (may raise: the disk is full, and nothing of these goes out)
        frames = np.array(e.frames)
        indexes = [rr.TimeColumn("frame", sequence=frames)]
        if not frame_only:
            indexes.append(rr.TimeColumn("time", duration=(frames - self.first_frame) / self.fps))
        self.rec.send_columns(
            path,
            indexes=indexes,
            columns=e.archetype.columns(**cols).partition(e.lengths),
        )


def colours_array(colours: list[tuple[int, int, int]]) -> np.ndarray:
    return np.array(colours, np.uint8).reshape(-1, 3)


def xyxy(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[x1, y1, x2, y2]`` -> (centres, half sizes)."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    return (b[:, :2] + b[:, 2:]) / 2.0, (b[:, 2:] - b[:, :2]) / 2.0
