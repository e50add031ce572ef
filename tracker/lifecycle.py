"""Track lifecycle rules as vectorised counters: birth, confirmation, reporting and deletion.

Two reporting rules exist. ``"sort"`` is the original SORT's: a track is reported while it has
``hit_streak >= min_hits`` consecutive matches (or during the first ``min_hits`` frames), so any
miss makes it earn ``min_hits`` matches again. ``"confirmed"`` is DeepSORT's: once a track has
been detected in ``min_hits`` frames (its birth included) it stays confirmed and is reported on
every frame it is matched, so a person who re-appears after an occlusion keeps being reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .errors import TrackerInputError

ReportRule = Literal["sort", "confirmed"]


@dataclass(frozen=True)
class LifecycleConfig:
    """When tracks are born, shown and removed."""

    max_age: int = 1  #: frames a confirmed track may stay unmatched before it is deleted
    min_hits: int = 3  #: matches needed before a track is reported (see module docstring)
    report_rule: ReportRule = "sort"
    #: frames an unconfirmed track may stay unmatched; ``None`` means ``max_age`` (SORT)
    max_age_tentative: int | None = None
    #: frames a confirmed track may stay unmatched in all while hidden behind a nearer track
    #: (misses in the open still count against ``max_age``); ``None`` means ``max_age``
    max_age_occluded: int | None = None
    #: a confirmed track found again after missing, where another track could have taken the same
    #: detection, is reported only once matched this many frames in a row (SORT and OC-SORT make every
    #: re-found track earn its hits again); 1: at once
    report_after_gap: int = 1
    #: a confirmed track hidden behind a nearer one since it was last matched is still reported, at its
    #: prediction, for up to this many frames (0: only matched tracks are reported)
    report_hidden: int = 0

    def __post_init__(self) -> None:
        if self.max_age < 0 or self.min_hits < 0:
            raise TrackerInputError("max_age and min_hits must be >= 0")
        if self.report_rule not in ("sort", "confirmed"):
            raise TrackerInputError(f"unknown report_rule {self.report_rule!r}")


#: the per-track counts, one int64 array each (``ids`` first), and the per-track flags, one bool array each
COUNTS = ("ids", "age", "hits", "hit_streak", "time_since_update", "open_misses", "hidden_run")
FLAGS = ("confirmed", "doubt", "reported_once")


class Counters:
    """Per-track lifecycle counters stored as parallel arrays, in track (creation) order: the ``COUNTS``
    (``open_misses``: unmatched frames not explained by an occluder; ``hidden_run``: unmatched frames in a row
    spent behind a nearer track) and the ``FLAGS`` (``confirmed``: reached ``min_hits`` at least once;
    ``doubt``: found again in a contested match, not yet matched often enough since)."""

    ids: np.ndarray
    age: np.ndarray
    hits: np.ndarray
    hit_streak: np.ndarray
    time_since_update: np.ndarray
    open_misses: np.ndarray
    hidden_run: np.ndarray
    confirmed: np.ndarray
    doubt: np.ndarray
    reported_once: np.ndarray

    def __init__(self) -> None:
        for name in COUNTS:
            setattr(self, name, np.empty(0, dtype=np.int64))
        for name in FLAGS:
            setattr(self, name, np.empty(0, dtype=bool))

    def __len__(self) -> int:
        return len(self.ids)

    def on_predict(self) -> None:
        """SORT's predict bookkeeping: age, streak reset after a miss, time since update."""
        self.age += 1
        self.hit_streak[self.time_since_update > 0] = 0
        self.time_since_update += 1

    def on_update(self, rows: np.ndarray, contested: np.ndarray | None = None) -> None:
        """Matched tracks; ``contested`` marks matches another track could have had (None: all could)."""
        refound = self.time_since_update[rows] > 1
        self.doubt[rows] |= refound if contested is None else refound & contested
        self.time_since_update[rows] = 0
        self.open_misses[rows] = 0
        self.hidden_run[rows] = 0
        self.hits[rows] += 1
        self.hit_streak[rows] += 1

    def add(self, new_ids: np.ndarray) -> None:
        """New tracks at the end: their ids, every count 0 and every flag off."""
        k = len(new_ids)
        self.ids = np.concatenate([self.ids, new_ids.astype(np.int64)])
        for name in COUNTS[1:]:
            setattr(self, name, np.concatenate([getattr(self, name), np.zeros(k, dtype=np.int64)]))
        for name in FLAGS:
            setattr(self, name, np.concatenate([getattr(self, name), np.zeros(k, dtype=bool)]))

    def keep(self, mask: np.ndarray) -> None:
        for name in COUNTS + FLAGS:
            setattr(self, name, getattr(self, name)[mask])

    def on_miss(self, rows: np.ndarray, occluded: np.ndarray) -> None:
        """Unmatched tracks this frame; those hidden behind a nearer track do not miss in the open."""
        self.open_misses[rows[~occluded]] += 1
        self.hidden_run[rows[occluded]] += 1
        self.hidden_run[rows[~occluded]] = 0

    def refresh_confirmed(self, config: LifecycleConfig) -> None:
        """Mark tracks that have now been seen often enough (births count as a detection)."""
        if config.report_rule == "sort":
            ready = self.hit_streak >= config.min_hits
        else:
            ready = self.hits + 1 >= config.min_hits
        self.confirmed |= ready

    def reported(self, config: LifecycleConfig, frame_count: int) -> np.ndarray:
        """Which tracks are output this frame."""
        fresh = self.time_since_update < 1
        if config.report_rule == "sort":
            return fresh & ((self.hit_streak >= config.min_hits) | (frame_count <= config.min_hits))
        shown = fresh & self.confirmed
        if config.report_hidden > 0:
            # hidden every frame since the last match, and not for too long
            shown |= self.confirmed & (self.hidden_run == self.time_since_update) & (self.hidden_run >= 1) & (self.hidden_run <= config.report_hidden)
        self.doubt &= self.hit_streak < config.report_after_gap
        shown &= ~self.doubt
        return shown

    def expired(self, config: LifecycleConfig) -> tuple[np.ndarray, np.ndarray]:
        """Tracks to delete now: (too old while confirmed, missed while still tentative)."""
        tentative_limit = config.max_age if config.max_age_tentative is None else config.max_age_tentative
        hidden_limit = config.max_age if config.max_age_occluded is None else config.max_age_occluded
        if hidden_limit == config.max_age:
            too_old = (self.time_since_update > config.max_age) & self.confirmed
        else:
            too_old = ((self.open_misses > config.max_age) | (self.time_since_update > hidden_limit)) & self.confirmed
        tentative = ~self.confirmed & (self.time_since_update > tentative_limit)
        return too_old, tentative
