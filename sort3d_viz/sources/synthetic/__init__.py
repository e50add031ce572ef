"""Synthetic occlusion scenes with exact depth: a source like any other (``synthetic:NAME``)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..frames import EVERYTHING, Frame, FrameNeeds, GroundTruth, Offers, SequenceInfo
from .render import RenderedFrame, Renderer
from .scenarios import DEFAULT_SCENARIO, SCENARIOS, DetectorNoise, Scenario, scenario

__all__ = ["DEFAULT_SCENARIO", "SCENARIOS", "Scenario", "SyntheticSource", "scenario", "simulate_detections"]



def simulate_detections(rendered: RenderedFrame, noise: DetectorNoise, rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """Detections from ground truth: missed under occlusion, jittered, plus false positives.

    Detection probability ramps linearly from 0 at ``min_visibility`` to ``detect_prob`` at
    ``full_visibility``; box edges get Gaussian noise proportional to box height.
    """
    ramp = np.clip((rendered.visibility - noise.min_visibility) / (noise.full_visibility - noise.min_visibility), 0, 1)
    detected = rng.random(len(rendered.ids)) < noise.detect_prob * ramp
    boxes = rendered.boxes[detected].copy()
    h = (boxes[:, 3] - boxes[:, 1])[:, None]
    boxes += rng.normal(0.0, noise.box_noise, boxes.shape) * h
    scores = np.clip(0.55 + 0.4 * rendered.visibility[detected] + rng.normal(0, 0.05, len(boxes)), 0.05, 1.0)
    n_fp = rng.poisson(noise.false_positives)
    fp_h = rng.uniform(0.12, 0.35, n_fp) * height
    fp_w = fp_h * rng.uniform(0.3, 0.5, n_fp)
    fp_x = rng.uniform(0, width - fp_w)
    fp_y = rng.uniform(height * 0.3, height - fp_h)
    fps = np.stack([fp_x, fp_y, fp_x + fp_w, fp_y + fp_h], axis=1)
    fp_scores = rng.uniform(0.3, 0.6, n_fp)
    boxes = np.concatenate([boxes, fps])
    scores = np.concatenate([scores, fp_scores])
    # Clip to the image like a real detector, and drop slivers.
    boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, width)
    boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, height)
    keep = ((boxes[:, 2] - boxes[:, 0]) >= 4) & ((boxes[:, 3] - boxes[:, 1]) >= 8)
    return np.concatenate([boxes, scores[:, None]], axis=1)[keep]


class SyntheticSource:
    """Frames of a named scenario, rendered on the fly, deterministic for a given seed."""

    def __init__(self, name: str, seed: int = 0, min_score: float = float("-inf")) -> None:
        self.scenario = scenario(name, seed=seed)
        self.min_score = min_score  #: its detections scoring below this are dropped (``run --min-score``)
        cam = self.scenario.camera
        self.info = SequenceInfo(
            name=f"synthetic-{name}", fps=self.scenario.fps, width=cam.width, height=cam.height,
            length=self.scenario.length, camera=cam, camera_moves=self.scenario.pan is not None,
        )
        self._renderer = Renderer(self.scenario)

    @property
    def offers(self) -> Offers:
        return Offers(detections=True, images=True, depth="gt", truth=True)

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:  # rendered whole: the detections need the picture
        sc = self.scenario
        for k in range(1, sc.length + 1):
            r = self._renderer.render(k)
            rng = np.random.default_rng([sc.seed, k])
            dets = simulate_detections(r, sc.noise, rng, self.info.width, self.info.height)
            dets = dets[dets[:, 4] >= self.min_score]
            truth = GroundTruth(ids=r.ids, boxes=r.boxes, visibility=r.visibility, centres_cam=r.centres_cam)
            yield Frame(index=k, detections=dets, image=r.image, depth=r.depth, truth=truth, camera_to_world=self.camera_to_world(k))

    def exact_image_motion(self, frame: int) -> np.ndarray:
        """The image motion into ``frame``: the affine closest to the exact homography over the image (identity when still)."""
        sc = self.scenario
        if sc.pan is None or frame <= 1:
            return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        H = sc.image_motion(frame)
        us, vs = np.meshgrid(np.linspace(0, self.info.width, 9), np.linspace(0, self.info.height, 7))
        src = np.column_stack([us.ravel(), vs.ravel(), np.ones(us.size)])
        dst = src @ H.T
        dst = dst[:, :2] / dst[:, 2:3]
        A, *_ = np.linalg.lstsq(src, dst, rcond=None)
        return A.T

    def camera_to_world(self, frame: int) -> np.ndarray | None:
        """The camera's pose at ``frame`` when it moves (None when it stands still: ``info.camera`` holds it)."""
        if self.scenario.pan is None:
            return None
        cam = self.scenario.camera_at(frame)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = cam.rotation_world_to_camera.T, cam.centre
        return T
