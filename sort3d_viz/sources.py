"""Turn what the user typed (``synthetic:NAME`` or a path) into a source."""

from __future__ import annotations

from pathlib import Path

from .frames import Source
from .motchallenge import MOTSequence, SequenceError
from .synthetic import DEFAULT_SCENARIO, SCENARIOS, SyntheticSource

SYNTHETIC_PREFIX = "synthetic:"
DEFAULT_SOURCE = SYNTHETIC_PREFIX + DEFAULT_SCENARIO


def open_source(spec: str, seed: int = 0, min_score: float = float("-inf")) -> Source:
    """``synthetic:NAME`` or a MOTChallenge sequence folder; raises SequenceError with a clear message."""
    if spec.startswith(SYNTHETIC_PREFIX):
        name = spec[len(SYNTHETIC_PREFIX):]
        if name not in SCENARIOS:
            raise SequenceError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
        return SyntheticSource(name, seed=seed)
    path = Path(spec)
    if not path.exists():
        raise SequenceError(f"{spec}: no such file or folder (a source is synthetic:NAME or a sequence folder)")
    if path.is_dir() and (path / "det" / "det.txt").exists():
        return MOTSequence(path, min_score=min_score)
    raise SequenceError(f"{spec}: not a sequence this version can read (expected a MOTChallenge folder with det/det.txt)")


def source_slug(spec: str) -> str:
    """A file-name-safe name for a source spec, used in default output paths."""
    if spec.startswith(SYNTHETIC_PREFIX):
        return spec[len(SYNTHETIC_PREFIX):]
    return Path(spec).resolve().name or "source"
