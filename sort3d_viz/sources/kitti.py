"""KITTI tracking sequences: labels, calibration and PointRCNN/AB3DMOT 3D detections; KITTI result rows.

Frames are numbered from 0 as in KITTI. Detection rows are
``frame, type(1=Pedestrian), x1, y1, x2, y2, score, h, w, l, x, y, z, rot_y, alpha`` with 3D boxes in
camera coordinates; their scores are logits and are mapped through a sigmoid so that score
thresholds mean the same as for image detectors.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.special import expit

from ..camera import PinholeCamera
from .frames import EVERYTHING, Frame, FrameNeeds, GroundTruth, Offers, SequenceInfo
from ..errors import SequenceError
from .text import check_table, read_text
from .calibration import read_poses
from .motchallenge import read_rows

DETECTIONS_DIR = "det_pointrcnn_Pedestrian"
POSES_DIR = "ego_poses_orbslam3"
DEFAULT_SIZE = (1242, 375)
KITTI_FPS = 10.0


def read_calibration(path: Path) -> np.ndarray:
    """The left colour camera's 3x4 projection ``P2``."""
    if not path.exists():
        raise SequenceError(f"{path}: no calibration file")
    for lineno, line in enumerate(read_text(path).splitlines(), 1):
        if line.startswith("P2:"):
            try:
                values = [float(v) for v in line.split()[1:]]
            except ValueError:
                raise SequenceError(f"{path}:{lineno}: P2 is not numeric") from None
            if len(values) != 12:
                raise SequenceError(f"{path}:{lineno}: P2 needs 12 numbers, found {len(values)}")
            P = np.array(values).reshape(3, 4)
            fx, fy = P[0, 0], P[1, 1]
            if not (np.isfinite(P).all() and fx > 0 and fy > 0 and abs(np.linalg.det(P[:, :3])) > 0):
                raise SequenceError(f"{path}:{lineno}: P2 is not a camera's projection (focal lengths {fx:.3g}, {fy:.3g}; "
                                    "it needs positive focal lengths and an invertible left 3x3)")
            return P
    raise SequenceError(f"{path}: no P2 line")


def read_labels(path: Path) -> list[tuple[int, int, str, np.ndarray, np.ndarray]]:
    """Label rows ``(frame, id, type, box[4], location_xyz[3])``; bad lines raise SequenceError."""
    rows = []
    for lineno, line in enumerate(read_text(path).splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 17:
            raise SequenceError(f"{path}:{lineno}: a KITTI label row has 17 fields, found {len(parts)}")
        try:
            nums = [float(v) for v in parts[3:17]]
            frame, tid = int(parts[0]), int(parts[1])
        except ValueError:
            raise SequenceError(f"{path}:{lineno}: non-numeric field") from None
        rows.append((frame, tid, parts[2], np.array(nums[3:7]), np.array(nums[10:13])))
    return rows


@dataclass
class KittiSequence:
    """One KITTI tracking sequence under a ``training`` root, pedestrians only."""

    root: Path
    seq: str
    #: after the sigmoid. PointRCNN's pedestrian logits run far higher than image detectors' scores and
    #: its false alarms score up to 0.9, so boxes below this are dropped; chosen on the KITTI train split
    #: (the 10 labelled sequences outside evaluate_tracking.seqmap.val), checked on val
    min_score: float = 0.85

    def __post_init__(self) -> None:
        self.root = Path(self.root)
        P2 = read_calibration(self.root / "calib" / f"{self.seq}.txt")
        det_file = self.root / DETECTIONS_DIR / f"{self.seq}.txt"
        if not det_file.exists():
            raise SequenceError(f"{det_file}: no 3D detections for sequence {self.seq}")
        dets = read_rows(det_file, 15)
        check_table(det_file, dets, slice(2, 15), first_frame=0)
        dets[:, 6] = expit(dets[:, 6])
        self._dets = dets[(dets[:, 1] == 1) & (dets[:, 6] >= self.min_score)]
        label_file = self.root / "label_02" / f"{self.seq}.txt"
        self._labels = read_labels(label_file) if label_file.exists() else None
        last = int(dets[:, 0].max()) if len(dets) else 0
        if self._labels:
            last = max(last, max(r[0] for r in self._labels))
        img_dir = self.root / "image_02" / self.seq
        self._img_dir = img_dir
        width, height = DEFAULT_SIZE
        first_img = next(iter(sorted(img_dir.glob("*.png"))), None) if img_dir.is_dir() else None
        if first_img is not None:
            im = cv2.imread(str(first_img))
            if im is not None:
                height, width = im.shape[:2]
        pose_file = self.root / POSES_DIR / f"{self.seq}.txt"
        self._poses = read_poses(pose_file) if pose_file.exists() else None
        if self._poses is not None and len(self._poses) < last + 1:
            raise SequenceError(f"{pose_file}: {len(self._poses)} poses for {last + 1} frames")
        K = P2[:, :3]
        camera = PinholeCamera(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], width=width, height=height)
        self.info = SequenceInfo(f"kitti-{self.seq}", KITTI_FPS, width, height, last + 1, camera, first_frame=0,
                                 camera_moves=self._poses is not None)

    def _truth(self, k: int) -> GroundTruth | None:
        if self._labels is None:
            return None
        rows = [r for r in self._labels if r[0] == k and r[2] == "Pedestrian"]
        if not rows:
            return GroundTruth(np.empty(0, np.int64), np.empty((0, 4)), np.empty(0), np.empty((0, 3)))
        return GroundTruth(
            np.array([r[1] for r in rows], np.int64), np.array([r[3] for r in rows]), np.ones(len(rows)),
            np.array([r[4] for r in rows]),
        )

    @property
    def offers(self) -> Offers:
        images = self._img_dir.is_dir() and any(self._img_dir.glob("*.png"))
        return Offers(detections=True, images=images, depth="detections", truth=self._labels is not None, results_format="kitti")

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:
        """Each frame's 3D detections and labels; its image is read only where ``needs`` asks."""
        for k in range(self.info.length):
            d = self._dets[self._dets[:, 0] == k]
            boxes = d[:, 2:7]
            half = np.maximum(d[:, 8], d[:, 9]) / 2.0  # half of max(w, l) of the 3D box
            z = d[:, 12]
            image = None
            img_path = self._img_dir / f"{k:06d}.png"
            if needs.images and img_path.exists():
                bgr = cv2.imread(str(img_path))
                if bgr is None:
                    raise SequenceError(f"{img_path}: unreadable image (frame {k})")
                image = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            yield Frame(index=k, detections=boxes, image=image, truth=self._truth(k), detection_depth=np.column_stack([z - half, z + half]),
                        camera_to_world=None if self._poses is None else self._poses[k])


def kitti_result_rows(frame: int, ids: np.ndarray, boxes: np.ndarray, scores: np.ndarray, locations: np.ndarray | None = None) -> list[str]:
    """KITTI tracking result lines: 2D boxes and, when known, the 3D bottom-centre ``x y z`` (camera metres)."""
    rows = []
    for k, (i, b, s) in enumerate(zip(ids, boxes, scores)):
        loc = locations[k] if locations is not None and np.isfinite(locations[k]).all() else (-1000.0, -1000.0, -1000.0)
        rows.append(
            f"{frame} {int(i)} Pedestrian -1 -1 -10 {b[0]:.2f} {b[1]:.2f} {b[2]:.2f} {b[3]:.2f} -1 -1 -1 "
            f"{loc[0]:.3f} {loc[1]:.3f} {loc[2]:.3f} -10 {s:.4f}"
        )
    return rows


def read_kitti_rows(path: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """``{frame: (ids, locations)}`` of a KITTI label or result file, pedestrians only."""
    out: dict[int, list] = {}
    for frame, tid, kind, _, loc in read_labels(path):
        if kind == "Pedestrian" and tid >= 0:
            out.setdefault(frame, []).append((tid, loc))
    return {f: (np.array([r[0] for r in rows]), np.array([r[1] for r in rows])) for f, rows in out.items()}


def kitti_sequences(root: Path) -> list[str]:
    """Sequence names that have 3D detections under a KITTI training root."""
    return sorted(p.stem for p in (Path(root) / DETECTIONS_DIR).glob("*.txt"))
