"""Trackers by name, each with its typed config: ``make_tracker("depth", max_age=20)``."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, NamedTuple

from .errors import TrackerInputError
from .depth import DepthConfig, DepthModel
from .seed3d import Euclid3DConfig, Euclid3DModel, IoU3DConfig, IoU3DModel
from .sort2d import Sort2DConfig, Sort2DModel
from .sort_fused import FusedSortTracker
from .tracker import KalmanFilter, Tracker


class TrackerSpec(NamedTuple):
    """What a tracker name stands for: its config class, its track model and a one-line description."""

    config: type
    model: Callable[[Any], Any]
    description: str
    #: a faster tracker on the same model giving the same records, used unless the filter is swapped
    fused: Callable[[Any, str], Tracker] | None = None


TRACKERS: dict[str, TrackerSpec] = {
    "depth": TrackerSpec(DepthConfig, DepthModel, "depth-aware SORT: metric depth state, IoU x depth gate, Mahalanobis recovery (default)"),
    "sort2d": TrackerSpec(Sort2DConfig, Sort2DModel, "the original SORT, output identical to it", FusedSortTracker),
    "iou3d": TrackerSpec(IoU3DConfig, IoU3DModel, "the seed's 3D-IoU variant"),
    "euclid3d": TrackerSpec(Euclid3DConfig, Euclid3DModel, "the seed's centroid / Euclidean variant; as the seed wrote it, its distance adds metres of depth to pixels, so depth weighs next to nothing and its --depth none twin tracks the same"),
}
DEFAULT_TRACKER = "depth"


def make_config(name: str, **overrides: Any) -> Any:
    """The config of tracker ``name`` with the given fields changed; unknown names raise TrackerInputError."""
    if name not in TRACKERS:
        raise TrackerInputError(f"unknown tracker {name!r}; choose from {', '.join(TRACKERS)}")
    config_cls = TRACKERS[name].config
    fields = {f.name for f in dataclasses.fields(config_cls)}
    unknown = set(overrides) - fields
    if unknown:
        raise TrackerInputError(f"tracker {name!r} has no setting {', '.join(sorted(unknown))}; it has {', '.join(sorted(fields))}")
    config = config_cls(**overrides)
    check_settings(config)
    return config


#: settings that are shares (overlaps, scores, weights between two terms, probabilities): they lie in [0, 1]
_SHARE_SUFFIXES = ("_threshold", "_score", "_iou", "_iou_untrusted", "metric_weight", "depth_reference", "manoeuvre_initial",
                   "noise_adaptation")
#: settings that must be above zero (a gate, a rate, a scale); every other number must not be negative
_POSITIVE = ("metric_gate", "frame_rate", "max_distance", "max_noise_scale", "max_measurement_noise_scale")


def check_settings(config: Any) -> None:
    """Refuse a setting outside the values it can take (``iou_threshold=7``, a negative age), naming it and its range."""
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if v is None or isinstance(v, (bool, str)) or not isinstance(v, (int, float)):
            continue
        if not math.isfinite(v):
            raise TrackerInputError(f"setting {f.name}={v}: must be a finite number")
        if f.name.endswith(_SHARE_SUFFIXES) and not 0.0 <= v <= 1.0:
            raise TrackerInputError(f"setting {f.name}={v:g}: must lie in [0, 1] (an overlap, a score or a share)")
        if f.name in _POSITIVE and v <= 0:
            raise TrackerInputError(f"setting {f.name}={v:g}: must be above 0")
        if v < 0:
            raise TrackerInputError(f"setting {f.name}={v:g}: must not be negative")


def make_tracker(name: str, kalman_filter: KalmanFilter | None = None, **overrides: Any) -> Tracker:
    """A fresh tracker by name (ids start at 1); ``kalman_filter`` swaps the filter arithmetic (and so
    runs the shared loop even where a fused step exists)."""
    config = make_config(name, **overrides)
    spec = TRACKERS[name]
    if spec.fused is not None and kalman_filter is None:
        return spec.fused(spec.model(config), name)
    return Tracker(spec.model(config), name=name, kalman_filter=kalman_filter)
