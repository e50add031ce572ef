"""Shared test fixtures: where ../shared lives, and skipping cleanly without it."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the benchmarks/ reference implementations
SHARED = ROOT.parent / "shared"


def shared_path(*parts: str) -> Path:
    """A path under ../shared, or skip the test with the reason when it is absent (tests use the ``shared`` fixture)."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} not present (the shared data folder is only on development and CI machines)")
    return p


@pytest.fixture
def shared() -> Callable[..., Path]:
    """``shared("data", "MOT15", ...)``: a path under ../shared, or the test is skipped with the reason."""
    return shared_path


@pytest.fixture
def shared_if_present() -> Callable[..., Path | None]:
    """``shared_if_present("data", ...)``: the path under ../shared, or None (for tests that also run without it)."""
    return lambda *parts: p if (p := SHARED.joinpath(*parts)).exists() else None
