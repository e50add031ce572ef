"""Named, seeded pedestrian scenarios on a ground plane: who walks where, and when.

A scenario is pure geometry: walkers with piecewise-linear paths (world metres, x right,
y forward from the camera), static occluders, the camera and detector noise settings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...camera import PinholeCamera
from ...errors import SequenceError


@dataclass(frozen=True)
class Walker:
    """One pedestrian: waypoints ``(frame, x, y)`` followed linearly; absent outside them."""

    track_id: int
    waypoints: tuple[tuple[float, float, float], ...]
    height: float = 1.75
    width: float = 0.5
    colour: tuple[int, int, int] = (200, 60, 60)

    def position(self, frame: int) -> np.ndarray | None:
        """Ground position ``(x, y)`` at ``frame`` or None when not in the scene."""
        times = np.array([w[0] for w in self.waypoints])
        if frame < times[0] or frame > times[-1]:
            return None
        xs = np.array([w[1] for w in self.waypoints])
        ys = np.array([w[2] for w in self.waypoints])
        return np.array([np.interp(frame, times, xs), np.interp(frame, times, ys)])


@dataclass(frozen=True)
class Occluder:
    """A static vertical panel facing the camera (a pillar, a sign) at ground position ``(x, y)``."""

    x: float
    y: float
    width: float
    height: float
    colour: tuple[int, int, int] = (90, 90, 110)


@dataclass(frozen=True)
class DetectorNoise:
    """How simulated detections depart from ground truth."""

    detect_prob: float = 0.97  #: chance a fully visible person is detected
    min_visibility: float = 0.35  #: below this visible fraction a person is never detected
    full_visibility: float = 0.7  #: above this the full ``detect_prob`` applies
    box_noise: float = 0.04  #: std of box edges as a fraction of box height
    false_positives: float = 0.3  #: mean false positives per frame


@dataclass(frozen=True)
class CameraPan:
    """The camera turns about the vertical through its centre, ``amplitude_deg * sin(2 pi frame / period)``.

    A turn about the centre moves the whole image by one homography (no parallax), so the image
    motion between frames is known exactly, as is the pose of every frame.
    """

    amplitude_deg: float = 15.0
    period_frames: float = 120.0

    def yaw_deg(self, frame: int) -> float:
        return self.amplitude_deg * float(np.sin(2.0 * np.pi * frame / self.period_frames))


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    length: int
    fps: float
    walkers: tuple[Walker, ...]
    occluders: tuple[Occluder, ...] = ()
    camera: PinholeCamera = field(
        default_factory=lambda: PinholeCamera.looking_at_ground(768, 576, focal=700.0, height_m=2.0, pitch_deg=6.0)
    )
    noise: DetectorNoise = DetectorNoise()
    seed: int = 0
    pan: CameraPan | None = None  #: a moving camera (None: it stands still)

    def camera_at(self, frame: int) -> PinholeCamera:
        """The camera as it is at ``frame``: ``camera`` turned by the pan, if any."""
        if self.pan is None:
            return self.camera
        a = np.radians(self.pan.yaw_deg(frame))
        turn = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])  # about world z
        cam = self.camera
        return PinholeCamera(cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height, rotation_world_to_camera=cam.rotation_world_to_camera @ turn.T, centre=cam.centre)

    def image_motion(self, frame: int) -> np.ndarray:
        """The exact homography (3x3) carrying frame ``frame - 1``'s pixels into ``frame``'s."""
        before, now = self.camera_at(frame - 1), self.camera_at(frame)
        K = now.K
        return K @ now.rotation_world_to_camera @ before.rotation_world_to_camera.T @ np.linalg.inv(K)


_PALETTE = [
    (220, 60, 60), (60, 120, 220), (60, 180, 90), (230, 170, 40), (160, 80, 200), (40, 190, 190),
    (240, 120, 160), (130, 100, 60), (200, 200, 70), (90, 90, 200), (230, 110, 50), (120, 200, 140),
]


def _colour(i: int) -> tuple[int, int, int]:
    return _PALETTE[i % len(_PALETTE)]


def crossing(seed: int = 0) -> Scenario:
    """Two people cross at different depths; the far, faster one is hidden behind the near one for a while."""
    walkers = (
        Walker(1, ((1, -3.5, 6.0), (90, 3.5, 6.0)), height=1.80, colour=_colour(0)),
        Walker(2, ((1, -7.0, 10.0), (90, 7.0, 10.4)), height=1.70, colour=_colour(1)),
        Walker(3, ((30, 5.0, 14.0), (90, -1.0, 13.0)), height=1.65, colour=_colour(2)),
    )
    return Scenario("crossing", crossing.__doc__ or "", 90, 10.0, walkers, seed=seed)


def long_occlusion(seed: int = 0) -> Scenario:
    """People walk behind a pillar and a slow couple; each is hidden for 1-2 seconds."""
    walkers = (
        Walker(1, ((1, -5.0, 10.0), (100, 5.0, 10.5)), colour=_colour(0)),
        Walker(2, ((1, 4.5, 12.0), (100, -4.5, 12.0)), height=1.68, colour=_colour(1)),
        # A couple walking the same way at different depths: the far one stays hidden.
        Walker(3, ((20, -4.0, 6.0), (60, -0.8, 6.0), (100, 2.4, 6.0)), height=1.85, colour=_colour(2)),
        Walker(4, ((20, -4.6, 9.0), (60, -1.0, 9.0), (100, 2.9, 9.3)), height=1.66, colour=_colour(3)),
    )
    occluders = (Occluder(0.0, 8.0, 0.9, 2.6),)
    return Scenario("long-occlusion", long_occlusion.__doc__ or "", 100, 10.0, walkers, occluders, seed=seed)


def crowd(seed: int = 0, people: int = 14, length: int = 150) -> Scenario:
    """A plaza with people walking in all directions at 4-20 m; many brief mutual occlusions."""
    rng = np.random.default_rng(1000 + seed)
    walkers = []
    for i in range(people):
        start = int(rng.integers(1, length // 3))
        end = int(min(length, start + rng.integers(length // 2, length)))
        n_legs = int(rng.integers(1, 4))
        times = np.linspace(start, end, n_legs + 1)
        x, y = rng.uniform(-5, 5), rng.uniform(5, 18)
        points = [(float(times[0]), float(x), float(y))]
        for k in range(1, n_legs + 1):
            speed = rng.uniform(0.08, 0.15)  # metres per frame at 10 fps: 0.8-1.5 m/s
            heading = rng.uniform(0, 2 * np.pi)
            dist = speed * (times[k] - times[k - 1])
            x = float(np.clip(x + dist * np.cos(heading), -6.0, 6.0))
            y = float(np.clip(y + dist * np.sin(heading), 4.0, 20.0))
            points.append((float(times[k]), x, y))
        walkers.append(
            Walker(i + 1, tuple(points), height=float(rng.uniform(1.55, 1.9)), width=float(rng.uniform(0.42, 0.56)), colour=_colour(i))
        )
    return Scenario("crowd", crowd.__doc__ or "", length, 10.0, tuple(walkers), seed=seed)


def panning(seed: int = 0) -> Scenario:
    """The camera pans left and right while people cross at different depths; its pose is known every frame."""
    walkers = (
        Walker(1, ((1, -4.0, 7.0), (120, 4.0, 7.5)), height=1.80, colour=_colour(0)),
        Walker(2, ((1, 5.0, 11.0), (120, -5.0, 10.5)), height=1.70, colour=_colour(1)),
        Walker(3, ((10, -6.0, 9.0), (70, 0.0, 9.0), (120, 1.5, 14.0)), height=1.66, colour=_colour(2)),
        Walker(4, ((30, 3.0, 5.5), (120, -3.0, 5.5)), height=1.75, colour=_colour(3)),
    )
    return Scenario("panning", panning.__doc__ or "", 120, 10.0, walkers, (Occluder(-1.0, 8.5, 0.8, 2.4),), seed=seed, pan=CameraPan())


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "crossing": crossing,
    "crowd": crowd,
    "long-occlusion": long_occlusion,
    "panning": panning,
}
DEFAULT_SCENARIO = "crossing"


def scenario(name: str, seed: int = 0) -> Scenario:
    """A scenario by name; unknown names raise SequenceError listing the known ones."""
    if name not in SCENARIOS:
        raise SequenceError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return SCENARIOS[name](seed=seed)
