"""Turn what the user typed into sources: ``synthetic:NAME``, a MOTChallenge sequence or folder of
sequences, a KITTI training root or one of its sequence files, a video file or a folder of images,
a camera (``webcam:0``) or a stream (``rtsp://…``).

One module per kind: ``frames`` (what every source yields), ``motchallenge``, ``kitti``, ``video``,
``stream``, ``synthetic``, and ``results`` (another tracker's results, read back for results lanes
and ``eval``)."""

from __future__ import annotations

from pathlib import Path

from .frames import Source
from .kitti import DETECTIONS_DIR, KittiSequence, kitti_sequences
from ..errors import SequenceError
from .motchallenge import MOTSequence, is_sequence_folder
from .synthetic import DEFAULT_SCENARIO, SCENARIOS, SyntheticSource
from .stream import StreamSource, is_stream
from .video import IMAGE_SUFFIXES, VIDEO_SUFFIXES, ImageFolderSource, VideoSource

SYNTHETIC_PREFIX = "synthetic:"
DEFAULT_SOURCE = SYNTHETIC_PREFIX + DEFAULT_SCENARIO


def _is_kitti_root(path: Path) -> bool:
    return path.is_dir() and (path / "calib").is_dir() and (path / DETECTIONS_DIR).is_dir()


def _kitti_score(min_score: float) -> dict[str, float]:
    return {} if min_score == float("-inf") else {"min_score": min_score}


def open_sources(spec: str, seed: int = 0, min_score: float = float("-inf")) -> list[Source]:
    """Every sequence ``spec`` names; raises SequenceError with a clear message."""
    if spec.startswith(SYNTHETIC_PREFIX):
        name = spec[len(SYNTHETIC_PREFIX):]
        if name not in SCENARIOS:
            raise SequenceError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
        return [SyntheticSource(name, seed=seed, min_score=min_score)]
    if is_stream(spec):
        return [StreamSource(spec)]
    path = Path(spec)
    if not path.exists():
        raise SequenceError(f"{spec}: no such file or folder (a source is synthetic:NAME, a sequence folder, a video or images)")
    if path.is_file():
        if path.suffix.lower() in VIDEO_SUFFIXES:
            return [VideoSource(path)]
        if path.suffix == ".txt" and _is_kitti_root(path.parent.parent):
            return [KittiSequence(path.parent.parent, path.stem, **_kitti_score(min_score))]
        raise SequenceError(f"{spec}: not a video ({', '.join(VIDEO_SUFFIXES)}) or a KITTI sequence file")
    if _is_kitti_root(path):
        return [KittiSequence(path, seq, **_kitti_score(min_score)) for seq in kitti_sequences(path)]
    if is_sequence_folder(path):
        return [MOTSequence(path, min_score=min_score)]
    subs = sorted(p for p in path.iterdir() if is_sequence_folder(p))
    if subs:
        return [MOTSequence(p, min_score=min_score) for p in subs]
    if any(p.suffix.lower() in IMAGE_SUFFIXES for p in path.iterdir()):
        return [ImageFolderSource(path)]
    raise SequenceError(f"{spec}: no sequence found (expected det/det.txt or img1/, sequence folders, a KITTI root, or images)")


def source_slug(source: Source) -> str:
    """A file-name-safe name for a source, used in default output paths.

    Synthetic scenes keep their ``synthetic-`` prefix, so a scene and its exported copy differ.
    """
    return source.info.name
