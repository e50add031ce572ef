"""Choosing what a run uses: detector and depth for a source, and the tracker configured to match.

``auto`` picks the source's own detections when it has them (else the shipped NanoDet on its
frames), and the best depth it offers: ground truth for synthetic scenes, the detections' own
for KITTI, ``depth/`` images for sensor data, the ground-plane model otherwise. Sources say what
they offer (``Source.offers``); a source is planned once (detector, depth) and each lane gets its
tracker from that plan (``lane_tracker``), the same for ``run``, ``bench`` and ``sweep``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tracker import TRACKERS, make_tracker

from .errors import UserError
from .depth import DepthSource, make_depth_source
from .descriptors import DescriptorConfig
from .detectors import Detector, make_detector
from .lane_tracker import LaneTracker
from .sources.frames import Source
from .peers import PEERS, PeerTracker, peer_name
from .replay import ResultsLane, is_results_lane


class PlanError(UserError):
    """A combination that cannot run (e.g. public detections on a plain video)."""


@dataclass
class SourcePlan:
    """What one source runs with, built once and shared by every lane: detector and depth source."""

    source: Source
    detector: Detector | None  #: None: the source's own detections
    detector_name: str
    depth: DepthSource
    depth_name: str  #: the resolved depth choice (``auto`` replaced by what the source offers)
    results_format: str  #: "mot" or "kitti"

    @property
    def shows_depth_maps(self) -> bool:
        """Whether the run has depth maps to show: its depth source makes them, or the frames carry their own."""
        return self.depth_name not in ("detections", "none") or self.source.offers.depth in ("gt", "sensor")


@dataclass
class RunPlan(SourcePlan):
    """A source plan with one lane's tracker (what ``plan`` returns)."""

    tracker: LaneTracker | None = None


def auto_depth(source: Source) -> str:
    """The best depth a source offers."""
    return source.offers.depth


def lane_names() -> list[str]:
    """Every tracker a run can use: ours, then the peers (which need the ``[peers]`` extra)."""
    return list(TRACKERS) + list(PEERS)


def plan_source(
    source: Source,
    detector: str = "auto",
    depth: str = "auto",
    score_threshold: float | None = None,
    descriptor_config: DescriptorConfig = DescriptorConfig(),
) -> SourcePlan:
    """Resolve ``auto`` choices from what the source offers and build its detector and depth source once."""
    name, offers = source.info.name, source.offers
    if detector == "auto":
        detector = "public" if offers.detections else "nanodet"
    if detector == "public":
        if not offers.detections:
            raise PlanError(f"{name}: has no detections of its own (det/det.txt); use --detector nanodet or a model file")
        det = None
    else:
        if not offers.images:
            raise PlanError(f"{name}: has no frames to run the detector {detector!r} on")
        det = make_detector(detector, score_threshold)
    depth = offers.depth if depth == "auto" else depth
    return SourcePlan(source, det, detector, make_depth_source(depth, source.info, descriptor_config), depth, offers.results_format)


@dataclass(frozen=True)
class LaneKind:
    """One kind of lane a ``-t`` name can ask for: which names it claims and how it builds the lane's tracker."""

    name: str
    claims: Callable[[str], bool]
    build: Callable[[SourcePlan, str, dict[str, Any]], LaneTracker]


def _results_lane(sp: SourcePlan, spec: str, overrides: dict[str, Any]) -> LaneTracker:
    if overrides:
        raise PlanError(f"{spec}: a results file is replayed as written; --set applies to our trackers only")
    return ResultsLane.open(spec, sp.source.info, sp.results_format, getattr(sp.source, "seq", None))


def _peer_lane(sp: SourcePlan, name: str, overrides: dict[str, Any]) -> LaneTracker:
    if overrides:
        raise PlanError(f"{name} runs with its own defaults; --set applies to our trackers only")
    return PeerTracker(name, sp.source.info.fps)


def _our_lane(sp: SourcePlan, name: str, overrides: dict[str, Any]) -> LaneTracker:
    """Ours: the user's settings, plus what the sequence and its depth imply unless the user said otherwise."""
    config_fields = {f.name for f in dataclasses.fields(TRACKERS[name].config)}
    overrides = dict(overrides)
    if sp.depth_name == "none" and "use_depth" in config_fields:
        overrides["use_depth"] = False  # the 2D twin: same motion in the image, same lifecycle
    implied = {"depth_noise_relative": sp.depth.noise_relative, "position": sp.depth.position, "frame_rate": sp.source.info.fps}
    if sp.depth_name == "none":
        del implied["depth_noise_relative"], implied["position"]
    for key, value in implied.items():
        if key in config_fields and key not in overrides:
            overrides[key] = value
    return make_tracker(name, **overrides)


#: the kinds of lane, asked in order: a results file (``results:PATH``), a peer, one of ours
LANE_KINDS = (
    LaneKind("results", is_results_lane, _results_lane),
    LaneKind("peer", lambda name: peer_name(name) is not None, _peer_lane),
    LaneKind("ours", lambda name: name in TRACKERS, _our_lane),
)


def lane_kind(name: str) -> LaneKind | None:
    """The first of ``LANE_KINDS`` that claims ``name`` (None: no lane of that name)."""
    return next((k for k in LANE_KINDS if k.claims(name)), None)


def unknown_lane(name: str) -> str:
    """The one line for a ``-t`` name no lane kind claims."""
    return f"unknown tracker {name!r}; choose from {', '.join(lane_names())}, or results:PATH (a results file or folder)"


def lane_tracker(sp: SourcePlan, tracker: str, overrides: dict[str, Any]) -> LaneTracker:
    """One lane's tracker for a planned source, built by the kind that claims its name (``lane_kind``)."""
    kind = lane_kind(tracker)
    if kind is None:
        raise PlanError(unknown_lane(tracker))
    return kind.build(sp, tracker, overrides)


def plan(
    source: Source,
    tracker: str,
    overrides: dict[str, Any],
    detector: str = "auto",
    depth: str = "auto",
    score_threshold: float | None = None,
    descriptor_config: DescriptorConfig = DescriptorConfig(),
) -> RunPlan:
    """A source plan and one lane's tracker together; raises PlanError / ValueError with a clear message."""
    sp = plan_source(source, detector, depth, score_threshold, descriptor_config)
    return RunPlan(**vars(sp), tracker=lane_tracker(sp, tracker, overrides))
