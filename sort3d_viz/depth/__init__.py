"""Depth sources: where each detection's depth range comes from (``--depth``).

``gt`` / ``sensor``: a depth map that comes with the frame (synthetic ground truth, or ``depth/``
images); ``geometry``: the ground-plane model; ``model:PATH.onnx``: a relative-depth network
aligned to geometry; ``detections``: depth carried by the detections (KITTI 3D boxes); ``none``.
Each source also states how noisy its depth is, which sets the depth tracker's noise model, and
hands the tracker the geometry it measured with: the ground plane (``geometry``), or the camera
with its pose (depth maps, the detections' own depth), so detections can be located in metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import PinholeCamera
from ..descriptors import DescriptorConfig, depth_range
from ..sources.frames import DEPTH_MAPS, NOTHING, PICTURES, Frame, SequenceInfo
from .estimate import DepthError, DepthEstimate, DepthSource, camera_pose
from .geometry import GroundPlaneFit, calibrated_depth_map, calibrated_foot_depth

__all__ = ["DepthError", "DepthEstimate", "DepthSource", "camera_pose", "make_depth_source"]

#: half the front-to-back extent given to a person when depth is known only at one point
BODY_HALF_DEPTH_M = 0.2


def _check_finite(frame: Frame, z: np.ndarray, what: str) -> np.ndarray:
    bad = ~np.isfinite(z).all(axis=1) | (z[:, 0] <= 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise DepthError(f"frame {frame.index}: {what} gives no valid depth for detection {i} (NaN, zero or negative)")
    return z


class NoDepth:
    """No depth at all: depth-aware trackers run as their 2D twins."""

    name = "none"
    noise_relative = 0.0
    position = "ground"
    needs = NOTHING

    def estimate(self, frame: Frame, dets: np.ndarray) -> DepthEstimate:
        return DepthEstimate(np.full((len(dets), 2), np.nan))


class MapDepth:
    """A metric depth map that comes with each frame (``gt`` for synthetic scenes, ``sensor`` otherwise)."""

    position = "camera"
    needs = DEPTH_MAPS

    def __init__(self, name: str, config: DescriptorConfig = DescriptorConfig(), noise_relative: float = 0.05,
                 camera: PinholeCamera | None = None) -> None:
        self.name, self.config, self.noise_relative, self.camera = name, config, noise_relative, camera

    def estimate(self, frame: Frame, dets: np.ndarray) -> DepthEstimate:
        if frame.depth is None:
            raise DepthError(f"frame {frame.index}: no depth map ({self.name} depth needs depth/{frame.index:06d}.png or .npy)")
        z = np.array([depth_range(frame.depth, b, self.config) for b in dets[:, :4]]).reshape(-1, 2)
        return DepthEstimate(_check_finite(frame, z, f"the {self.name} depth map"), frame.depth, camera=camera_pose(self.camera, frame))


class DetectionDepth:
    """Depth carried by the detections themselves (KITTI's 3D detections)."""

    name = "detections"
    noise_relative = 0.02
    position = "camera"
    needs = NOTHING

    def __init__(self, camera: PinholeCamera | None = None) -> None:
        self.camera = camera

    def estimate(self, frame: Frame, dets: np.ndarray) -> DepthEstimate:
        if frame.detection_depth is None:
            raise DepthError(f"frame {frame.index}: these detections carry no depth; choose another --depth")
        z = _check_finite(frame, frame.detection_depth, "the detections' own depth")
        return DepthEstimate(z, camera=camera_pose(self.camera, frame))


class GeometryDepth:
    """Ground-plane depth: exact with a calibrated camera, else self-calibrated from the boxes (see geometry.py)."""

    name = "geometry"
    #: self-calibrated ground-plane depth errs by ~20% (box bottoms jitter, the ground is not flat)
    noise_relative = 0.20
    position = "ground"

    #: the display map (self-calibrated, or of a moving camera) is recomputed this often; stored once per refresh
    map_refresh_frames = 25

    def __init__(self, info: SequenceInfo, min_score: float = 0.5, focal: float | None = None) -> None:
        self.camera = info.camera
        width = info.width or 1920
        self.fit = GroundPlaneFit(focal=focal or (info.camera.fy if info.camera else float(width)))
        self.min_score = min_score
        self.info = info
        #: the boxes alone; the frame only sizes the display map where the sequence does not say its size
        self.needs = PICTURES if not (info.width and info.height) else NOTHING
        self._map = calibrated_depth_map(info.camera) if info.camera is not None else None
        self._ground = info.camera.ground_plane() if info.camera is not None else None

    def estimate(self, frame: Frame, dets: np.ndarray) -> DepthEstimate:
        if self.camera is not None and frame.camera_to_world is not None:
            camera = self.camera.moved_to(frame.camera_to_world)  # a moving, calibrated camera
            z = calibrated_foot_depth(camera, dets[:, :4])
            if frame.index % self.map_refresh_frames == 0 or self._map is None:
                self._map = calibrated_depth_map(camera)  # the display map only: depth itself is exact every frame
            depth_map = self._map
            ground = camera.ground_plane()
        elif self.camera is not None:
            z = calibrated_foot_depth(self.camera, dets[:, :4])
            depth_map = self._map
            ground = self._ground
        else:
            self.fit.add(dets[dets[:, 4] >= self.min_score, :4])
            z = self.fit.depth(dets[:, :4])
            h = frame.image.shape[0] if frame.image is not None else self.info.height
            w = frame.image.shape[1] if frame.image is not None else self.info.width
            if self._map is None or frame.index % self.map_refresh_frames == 0:
                self._map = self.fit.depth_map(w, h) if w and h else None
            depth_map = self._map
            ground = self.fit.ground_plane(w, h) if w and h else None
        # Feet above the horizon (a bad box) get the depth their height implies instead.
        by_height = self.fit.focal * self.fit.person_height / np.maximum(dets[:, 3] - dets[:, 1], 1.0)
        z = np.where(np.isfinite(z) & (z > 0), z, by_height)
        return DepthEstimate(np.column_stack([z - BODY_HALF_DEPTH_M, z + BODY_HALF_DEPTH_M]), depth_map, ground=ground)


def make_depth_source(spec: str, info: SequenceInfo, config: DescriptorConfig = DescriptorConfig()) -> DepthSource:
    """A depth source by name: gt, sensor, geometry, detections, none or model:PATH.onnx."""
    if spec in ("gt", "sensor"):
        return MapDepth(spec, config, camera=info.placing_camera())
    if spec == "geometry":
        return GeometryDepth(info)
    if spec == "detections":
        return DetectionDepth(info.placing_camera())
    if spec == "none":
        return NoDepth()
    if spec.startswith("model:"):
        if not spec[len("model:"):].strip():
            raise DepthError("--depth model: needs the model's file: model:PATH.onnx")
        from .model import ModelDepth

        return ModelDepth(Path(spec[len("model:"):]), GeometryDepth(info), config)
    raise DepthError(f"unknown depth source {spec!r}: use gt, sensor, geometry, detections, none or model:PATH.onnx")
