"""Ray-cast rendering of a scenario frame: RGB, exact metric depth and per-person visibility.

Every pixel's depth is the exact camera-z distance of the first surface its ray hits (ground
plane, back wall, occluders, pedestrians as camera-facing silhouettes), so depth is known exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scenarios import Occluder, Scenario, Walker

BACK_WALL_Y = 26.0  #: metres in front of the camera where the back wall stands
#: background colours, indexed by 2 * on-the-ground + light square or stripe
_PALETTE = np.array([[185, 175, 155], [200, 190, 170], [120, 122, 118], [150, 150, 145]], np.float64)


@dataclass(frozen=True)
class RenderedFrame:
    image: np.ndarray  #: (H, W, 3) uint8 RGB
    depth: np.ndarray  #: (H, W) float32 metres (camera z); 0 where nothing is hit
    ids: np.ndarray  #: track ids present this frame
    boxes: np.ndarray  #: (K, 4) amodal [x1, y1, x2, y2] of each person's full silhouette
    visibility: np.ndarray  #: (K,) fraction of the silhouette that is visible in the image
    feet_world: np.ndarray  #: (K, 3) ground position in world metres
    centres_cam: np.ndarray  #: (K, 3) body centre in camera metres


class Renderer:
    """Renders frames of one scenario; the background is computed once per camera pose."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        cam = scenario.camera
        self._us, self._vs = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
        self._pose: tuple[bytes, bytes] | None = None
        self._look(cam)

    def _look(self, cam) -> None:
        """Point the renderer through ``cam`` (rays and background are recomputed only when the pose changes)."""
        pose = (cam.rotation_world_to_camera.tobytes(), cam.centre.tobytes())
        if pose == self._pose:
            return
        self._pose, self.camera = pose, cam
        self._rays = cam.pixel_rays_world(self._us, self._vs)
        self.background, self.background_depth = self._background(self._rays)

    def _background(self, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Colour and depth where each ray meets the ground (a checkerboard) or the back wall (stripes), fogged."""
        c = self.camera.centre
        with np.errstate(divide="ignore", invalid="ignore"):
            t_ground = np.where(rays[..., 2] < 0, -c[2] / rays[..., 2], np.inf)
            t_wall = np.where(rays[..., 1] > 0, (BACK_WALL_Y - c[1]) / rays[..., 1], np.inf)
            t = np.minimum(t_ground, t_wall)
            hit_x, hit_y = c[0] + rays[..., 0] * t, c[1] + rays[..., 1] * t
            ground = t_ground <= t_wall
            light = np.where(ground, (np.floor(hit_x) + np.floor(hit_y)) % 2 > 0, np.floor(hit_x * 1.5) % 2 > 0)
        # one of four colours per pixel: (wall, ground) x (dark, light)
        img = _PALETTE[2 * ground + light]
        fog = np.clip(t / 60.0, 0, 0.5)[..., None]
        img *= 1 - fog
        img += 210 * fog
        depth = np.where(np.isfinite(t), t, 0.0).astype(np.float32)
        return img.astype(np.uint8), depth

    def _billboard(self, foot: np.ndarray, width: float, height: float):
        """Pixel window of a camera-facing vertical panel, with each pixel's lateral offset, height and depth."""
        cam = self.camera
        c = cam.centre
        normal = np.array([c[0] - foot[0], c[1] - foot[1], 0.0])
        normal /= np.linalg.norm(normal)
        tangent = np.array([-normal[1], normal[0], 0.0])
        base = np.array([foot[0], foot[1], 0.0])
        corners = np.array([base + s * tangent * width / 2 + np.array([0, 0, h]) for s in (-1, 1) for h in (0.0, height)])
        corners_cam = cam.world_to_camera(corners)
        if (corners_cam[:, 2] < 0.2).any():
            return None
        px = cam.project(corners_cam)
        box = np.array([px[:, 0].min(), px[:, 1].min(), px[:, 0].max(), px[:, 1].max()])
        x0, y0 = max(int(np.floor(box[0])) - 1, 0), max(int(np.floor(box[1])) - 1, 0)
        x1, y1 = min(int(np.ceil(box[2])) + 1, cam.width), min(int(np.ceil(box[3])) + 1, cam.height)
        if x1 <= x0 or y1 <= y0:
            return box, None
        rays = self._rays[y0:y1, x0:x1]
        t = (normal @ (base - c)) / (rays @ normal)
        hit = c + rays * t[..., None]
        lateral = (hit - base) @ tangent
        return box, (slice(y0, y1), slice(x0, x1), lateral, hit[..., 2], t)

    @staticmethod
    def _silhouette(lateral: np.ndarray, hz: np.ndarray, w: Walker) -> tuple[np.ndarray, np.ndarray]:
        """Mask of a person's body and its colour per pixel (head, torso, legs)."""
        H, W = w.height, w.width
        head = lateral**2 + (hz - 0.92 * H) ** 2 <= (0.075 * H) ** 2
        torso = (hz >= 0.48 * H) & (hz <= 0.845 * H) & (np.abs(lateral) <= W / 2)
        legs = (hz >= 0) & (hz < 0.48 * H) & (np.abs(np.abs(lateral) - 0.2 * W) <= 0.16 * W)
        colour = np.zeros(lateral.shape + (3,), np.float32)
        colour[legs] = (55, 55, 75)
        colour[torso] = w.colour
        colour[head] = (225, 190, 160)
        return head | torso | legs, colour

    def render(self, frame: int) -> RenderedFrame:
        sc = self.scenario
        self._look(sc.camera_at(frame))
        cam = self.camera
        image = self.background.astype(np.float32).copy()
        depth = self.background_depth.copy()
        owner = np.zeros(depth.shape, np.int64)  # 0 background, -1 occluder, id of a person
        totals: dict[int, int] = {}
        ids, boxes, feet, centres = [], [], [], []

        items: list[tuple[Walker | Occluder, np.ndarray]] = []
        for occ in sc.occluders:
            items.append((occ, np.array([occ.x, occ.y])))
        for w in sc.walkers:
            pos = w.position(frame)
            if pos is not None:
                items.append((w, pos))
        for obj, pos in items:
            is_walker = isinstance(obj, Walker)
            out = self._billboard(pos, obj.width, obj.height)
            if out is None:
                continue
            box, window = out
            if is_walker:
                if box[2] <= 0 or box[0] >= cam.width or box[3] <= 0 or box[1] >= cam.height:
                    continue
                ids.append(obj.track_id)
                boxes.append(box)
                feet.append([pos[0], pos[1], 0.0])
                centres.append(cam.world_to_camera(np.array([[pos[0], pos[1], obj.height / 2]]))[0])
            if window is None:
                totals[obj.track_id if is_walker else -1] = 0
                continue
            ys, xs, lateral, hz, t = window
            if is_walker:
                mask, colour = self._silhouette(lateral, hz, obj)
                shade = np.clip(1.15 - t / 40.0, 0.6, 1.1)[..., None]
                colour = colour * shade
            else:
                mask = (np.abs(lateral) <= obj.width / 2) & (hz >= 0) & (hz <= obj.height)
                colour = np.broadcast_to(np.array(obj.colour, np.float32), lateral.shape + (3,))
            closer = mask & (t < depth[ys, xs])
            depth[ys, xs] = np.where(closer, t, depth[ys, xs])
            image[ys, xs] = np.where(closer[..., None], colour, image[ys, xs])
            key = obj.track_id if is_walker else -1
            owner[ys, xs] = np.where(closer, key, owner[ys, xs])
            if is_walker:
                full_area = max((box[2] - box[0]) * (box[3] - box[1]), 1e-9)
                window_area = (xs.stop - xs.start) * (ys.stop - ys.start)
                # Pixels of the silhouette inside the image, scaled to the whole (possibly cut) box.
                totals[obj.track_id] = mask.sum() / max(min(window_area / full_area, 1.0), 1e-9)

        counts = np.bincount(owner[owner > 0].ravel(), minlength=max(ids, default=0) + 1) if ids else np.zeros(1)
        vis = np.array([counts[i] / totals[i] if totals.get(i, 0) > 0 else 0.0 for i in ids])
        return RenderedFrame(
            image=np.clip(image, 0, 255).astype(np.uint8),
            depth=depth.astype(np.float32),
            ids=np.array(ids, np.int64),
            boxes=np.array(boxes, float).reshape(-1, 4),
            visibility=np.clip(vis, 0.0, 1.0),
            feet_world=np.array(feet, float).reshape(-1, 3),
            centres_cam=np.array(centres, float).reshape(-1, 3),
        )
