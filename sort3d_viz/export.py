"""``sort3d-viz export``: one lane's camera view of a recording as a video clip, drawn with OpenCV (no viewer).

Everything comes from the ``.rrd`` itself: the stored frames (or a dark canvas of the camera's
size when the run kept none), the lane's track boxes with their ids and colours, each track's
trail, and the event markers (ID switches, lost, recovered people) fading as they do in the viewer.
For a bug report or a slide.
"""

from __future__ import annotations

from collections import defaultdict, deque
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .errors import UserError
from .recording import layout as L
from .recording.palette import track_colour
from .recording.readback import RrdReader, event_rows, lane_facts

#: how long a marker stays on screen, and trails' length, in frames (as the recording draws them)
MARKER_FRAMES = 15
TRAIL_FRAMES = 30
#: marker colours by event kind (BGR for OpenCV, from the recording's own)
_MARKERS = {k: tuple(reversed(c)) for k, c in L.MARKER_COLOURS.items()}
_LABEL = {"id_switch": "ID switch", "lost": "lost", "recovered": "recovered", "occlusion": "occluded"}


class ExportError(UserError):
    """A recording or frame range that cannot be exported (the message names the file)."""


@dataclass
class Clip:
    frames: int  #: frames written
    first: int
    last: int
    size: tuple[int, int]
    fps: float


def _rows(path: Path, entity: str, components: tuple[str, ...]) -> dict[int, dict[str, object]]:
    """``{frame: {component: arrow value}}`` of one entity (the last row of each frame), left as Arrow until drawn."""
    entity = "/" + entity
    out: dict[int, dict[str, object]] = {}
    for chunk in RrdReader(path).stream().filter(content=entity):
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        if "frame" not in batch.schema.names:
            continue
        frames = batch.column("frame").to_pylist()
        cols = {c: batch.column(c) for c in components if c in batch.schema.names}
        for k, f in enumerate(frames):
            row = out.setdefault(int(f), {})
            for c, col in cols.items():
                if col[k].is_valid:
                    row[c] = col[k]
    return out


def _frame_rate(path: Path, entity: str, lane: str) -> float | None:
    """Frames per second: the lane's run facts say it; recordings written before they did had a ``time`` timeline."""
    fps = lane_facts(path).get(lane, {}).get("fps")
    if fps:
        return float(fps)
    entity = "/" + entity
    for chunk in RrdReader(path).stream().filter(content=entity):
        b = chunk.to_record_batch()
        if chunk.entity_path == entity and {"frame", "time"} <= set(b.schema.names) and b.num_rows > 1:
            f = np.array(b.column("frame").to_pylist(), float)
            t = b.column("time").cast("int64").to_numpy() / 1e9  # nanoseconds
            if f[-1] > f[0] and t[-1] > t[0]:
                return float((f[-1] - f[0]) / (t[-1] - t[0]))
    return None


def _image_size(path: Path) -> tuple[int, int]:
    rows = _rows(path, L.IMAGE, ("Pinhole:resolution",))
    for row in rows.values():
        if "Pinhole:resolution" in row:
            w, h = row["Pinhole:resolution"].as_py()[0]  # type: ignore[attr-defined]
            return int(w), int(h)
    for chunk in RrdReader(path).stream().filter(content="/" + L.IMAGE):  # static pinhole (frame -1)
        b = chunk.to_record_batch()
        if chunk.entity_path == "/" + L.IMAGE and "Pinhole:resolution" in b.schema.names:
            w, h = b.column("Pinhole:resolution")[0].as_py()[0]
            return int(w), int(h)
    raise ExportError(f"{path}: holds no camera (not written by sort3d-viz run?)")


def lane_entity(path: Path, lane: str | None) -> tuple[str, str]:
    """The lane to draw (the only one, or the one named) and where its 2D track boxes live."""
    lanes = sorted(lane_facts(path))
    if not lanes:
        raise ExportError(f"{path}: holds no tracker lanes (not written by sort3d-viz run?)")
    if lane is None and len(lanes) > 1:
        raise ExportError(f"{path}: holds the lanes {', '.join(lanes)}; choose one with --lane")
    if lane is None:
        lane = lanes[0]
    elif lane not in lanes:
        raise ExportError(f"{path}: no lane {lane!r}; it holds {', '.join(lanes)}")
    return lane, L.lane_path(lane if len(lanes) > 1 else "", L.TRACKS_2D)


@dataclass
class ClipData:
    """What a clip is drawn from, read out of the recording: plain arrays, so a child process can hand it back."""

    lane: str
    size: tuple[int, int]
    fps: float | None
    first: int  #: the clip's frames, inclusive
    last: int
    #: frame -> (ids, centres (K, 2), half sizes (K, 2)), from the lane's first frame on (trails start before the clip)
    tracks: dict[int, tuple[list[int], np.ndarray, np.ndarray]]
    images: dict[int, bytes]  #: the clip's stored frames (JPEG)
    events: list[dict]


def read_clip(path: Path, lane: str | None = None, frames: tuple[int, int] | None = None) -> ClipData | str:
    """The clip's data, or a line saying why there is none (run through ``readback.read_isolated``)."""
    try:
        lane, entity = lane_entity(path, lane)
        rows = _rows(path, entity, ("Boxes2D:centers", "Boxes2D:half_sizes", "Boxes2D:class_ids"))
        if not rows:
            raise ExportError(f"{path}: lane {lane!r} has no track boxes")
        first, last = min(rows), max(rows)
        if frames is not None:
            lo, hi = frames
            if hi < first or lo > last or lo > hi:
                raise ExportError(f"{path}: frames {lo}:{hi} are outside the recording's {first}:{last}")
            first, last = max(lo, first), min(hi, last)
        tracks = {}
        for f, row in rows.items():
            if f > last:
                continue
            ids = row["Boxes2D:class_ids"].as_py() if "Boxes2D:class_ids" in row else []  # type: ignore[attr-defined]
            shape = (len(ids), 2)
            centres = np.array(row["Boxes2D:centers"].as_py(), float).reshape(shape) if ids else np.empty((0, 2))  # type: ignore[attr-defined]
            half = np.array(row["Boxes2D:half_sizes"].as_py(), float).reshape(shape) if ids else np.empty((0, 2))  # type: ignore[attr-defined]
            tracks[f] = (ids, centres, half)
        images = {f: bytes(v["EncodedImage:blob"].values[0].values.to_numpy(zero_copy_only=False))  # type: ignore[attr-defined]
                  for f, v in _rows(path, L.RGB, ("EncodedImage:blob",)).items() if first <= f <= last and "EncodedImage:blob" in v}
        events = [e for e in event_rows(path) if e.get("tracker", lane) in (lane, None) and e["kind"] in _MARKERS and e.get("u") is not None]
        return ClipData(lane, _image_size(path), _frame_rate(path, entity, lane), first, last, tracks, images, events)
    except ExportError as exc:
        return str(exc)


def draw_clip(data: ClipData, out: Path, fps: float | None = None) -> Clip:
    """Draw the clip into ``out`` (``.mp4`` or ``.avi``): frames, boxes with ids, trails, fading event markers."""
    fps = fps or data.fps or 25.0
    out = Path(out)
    fourcc = cv2.VideoWriter_fourcc(*("mp4v" if out.suffix.lower() == ".mp4" else "MJPG"))
    writer = cv2.VideoWriter(str(out), fourcc, fps, data.size)
    if not writer.isOpened():
        raise ExportError(f"{out}: OpenCV cannot write this video (use a .mp4 or .avi name)")
    trails: dict[int, deque] = defaultdict(lambda: deque(maxlen=TRAIL_FRAMES))
    written = 0
    try:
        for f in range(min(data.tracks), data.last + 1):
            ids, centres, half = data.tracks.get(f, ([], np.empty((0, 2)), np.empty((0, 2))))
            for i, c, h in zip(ids, centres, half):
                trails[int(i)].append((f, (int(c[0]), int(c[1] + h[1]))))  # feet: where a person walks
            if f < data.first:
                continue  # trails start before the clip does
            canvas = _background(data.images.get(f), data.size)
            _draw_trails(canvas, trails, f)
            for i, c, h in zip(ids, centres, half):
                colour = tuple(reversed(track_colour(int(i))))
                p0, p1 = (int(c[0] - h[0]), int(c[1] - h[1])), (int(c[0] + h[0]), int(c[1] + h[1]))
                cv2.rectangle(canvas, p0, p1, colour, 2, cv2.LINE_AA)
                _label(canvas, f"#{int(i)}", (p0[0], p0[1] - 4), colour)
            _draw_events(canvas, [e for e in data.events if 0 <= f - e["frame"] < MARKER_FRAMES], f)
            _label(canvas, f"{data.lane}  frame {f}", (10, 28), (255, 255, 255), 0.8)
            writer.write(canvas)
            written += 1
    finally:
        writer.release()
    return Clip(written, data.first, data.last, data.size, fps)


def _background(jpeg: bytes | None, size: tuple[int, int]) -> np.ndarray:
    if jpeg:
        bgr = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if bgr is not None and (bgr.shape[1], bgr.shape[0]) == size:
            return bgr
    return np.full((size[1], size[0], 3), 32, np.uint8)  # no frames stored: the boxes on a dark canvas


def _draw_trails(canvas: np.ndarray, trails: dict[int, deque], frame: int) -> None:
    for i, pts in trails.items():
        recent = [p for f, p in pts if frame - f < TRAIL_FRAMES and f <= frame]
        if len(recent) > 1:
            cv2.polylines(canvas, [np.array(recent, np.int32)], False, tuple(reversed(track_colour(i))), 2, cv2.LINE_AA)


def _draw_events(canvas: np.ndarray, events: list[dict], frame: int) -> None:
    for k, e in enumerate(events):
        fade = 1.0 - (frame - e["frame"]) / MARKER_FRAMES
        colour = tuple(int(c * (0.35 + 0.65 * fade)) for c in _MARKERS[e["kind"]])
        centre = (int(e["u"]), int(e["v"]))
        cv2.circle(canvas, centre, int(14 + 10 * (1 - fade)), colour, 3, cv2.LINE_AA)
        text = _LABEL[e["kind"]] + (f" #{e['old_track']}->#{e['track']}" if e["kind"] == "id_switch" else "")
        _label(canvas, text, (centre[0] + 26, centre[1] + 5 + 20 * k), colour)  # stacked: markers often share a place


def _label(canvas: np.ndarray, text: str, at: tuple[int, int], colour: tuple, scale: float = 0.6) -> None:
    """Text with a dark outline, readable on any frame."""
    cv2.putText(canvas, text, at, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 4, cv2.LINE_AA)
    cv2.putText(canvas, text, at, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 2, cv2.LINE_AA)
