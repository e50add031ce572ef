"""Choosing what a run uses: detector and depth for a source, and the tracker configured to match.

``auto`` picks the source's own detections when it has them (else the shipped NanoDet on its
frames), and the best depth it offers: ground truth for synthetic scenes, the detections' own
for KITTI, ``depth/`` images for sensor data, the ground-plane model otherwise.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from tracker import TRACKERS, Tracker, make_tracker

from .depth import DepthSource, make_depth_source
from .descriptors import DescriptorConfig
from .detectors import Detector, make_detector
from .frames import Source
from .kitti import KittiSequence
from .motchallenge import MOTSequence
from .peers import PEERS, PeerTracker
from .synthetic import SyntheticSource
from .video import ImageFolderSource, VideoSource


class PlanError(ValueError):
    """A combination that cannot run (e.g. public detections on a plain video)."""


@dataclass
class RunPlan:
    source: Source
    detector: Detector | None  #: None: the source's own detections
    detector_name: str
    depth: DepthSource
    tracker: Tracker | PeerTracker
    results_format: str  #: "mot" or "kitti"


def _has_detections(source: Source) -> bool:
    if isinstance(source, MOTSequence):
        return source.has_detections
    return not isinstance(source, (VideoSource, ImageFolderSource))


def _has_images(source: Source) -> bool:
    if isinstance(source, MOTSequence):
        return source.has_images
    return isinstance(source, (VideoSource, ImageFolderSource, SyntheticSource))


def auto_depth(source: Source) -> str:
    if isinstance(source, SyntheticSource):
        return "gt"
    if isinstance(source, KittiSequence):
        return "detections"
    if isinstance(source, MOTSequence) and source.depth_dir.is_dir() and any(source.depth_dir.iterdir()):
        return "sensor"
    return "geometry"


def lane_names() -> list[str]:
    """Every tracker a run can use: ours, then the peers (which need the ``[peers]`` extra)."""
    return list(TRACKERS) + list(PEERS)


def plan(
    source: Source,
    tracker: str,
    overrides: dict[str, Any],
    detector: str = "auto",
    depth: str = "auto",
    score_threshold: float | None = None,
    descriptor_config: DescriptorConfig = DescriptorConfig(),
) -> RunPlan:
    """Resolve ``auto`` choices and build the tracker; raises PlanError / ValueError with a clear message."""
    name = source.info.name
    if detector == "auto":
        detector = "public" if _has_detections(source) else "nanodet"
    if detector == "public":
        if not _has_detections(source):
            raise PlanError(f"{name}: has no detections of its own (det/det.txt); use --detector nanodet or a model file")
        det = None
    else:
        if not _has_images(source):
            raise PlanError(f"{name}: has no frames to run the detector {detector!r} on")
        det = make_detector(detector, score_threshold)
    depth = auto_depth(source) if depth == "auto" else depth
    depth_source = make_depth_source(depth, source.info, descriptor_config)
    results_format = "kitti" if isinstance(source, KittiSequence) else "mot"
    if tracker in PEERS:
        if overrides:
            raise PlanError(f"{tracker} runs with its own defaults; --set applies to our trackers only")
        return RunPlan(source, det, detector, depth_source, PeerTracker(tracker, source.info.fps), results_format)
    config_fields = {f.name for f in dataclasses.fields(TRACKERS[tracker].config)}
    overrides = dict(overrides)
    if depth == "none" and "use_depth" in config_fields:
        overrides["use_depth"] = False  # the 2D twin: same motion in the image, same lifecycle
    # What the sequence and its depth source say, unless the user said otherwise.
    implied = {"depth_noise_relative": depth_source.noise_relative, "position": depth_source.position, "frame_rate": source.info.fps}
    if depth == "none":
        del implied["depth_noise_relative"], implied["position"]
    for key, value in implied.items():
        if key in config_fields and key not in overrides:
            overrides[key] = value
    return RunPlan(
        source=source,
        detector=det,
        detector_name=detector,
        depth=depth_source,
        tracker=make_tracker(tracker, **overrides),
        results_format=results_format,
    )
