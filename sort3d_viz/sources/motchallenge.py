"""MOTChallenge sequence folders: reading det/gt files and ``seqinfo.ini``, writing sequences (the
calibration beside them is read by ``calibration``, results rows by ``results``).

Rows are ``frame, id, x, y, w, h, conf, ...`` with 1-based frames and top-left boxes.
A problem in a file is reported as ``SequenceError`` naming the file and line.
"""

from __future__ import annotations

import configparser
import dataclasses
import json
import math
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np

from .frames import EVERYTHING, Frame, FrameNeeds, FrameRows, GroundTruth, Offers, SequenceInfo, Source
from ..errors import SequenceError
from .calibration import (CAM_PARA, GMC_FILE, POSES_FILE, camera_from_cam_para, camera_from_json, camera_to_json, read_image_motion,
                          read_poses)
from .text import MAX_FRAMES, MAX_SIDE, check_readable_file, check_table, read_text


def read_rows(path: Path, min_columns: int) -> np.ndarray:
    """Numeric CSV rows of a MOT text file as an ``(N, C)`` array; bad lines raise ``SequenceError``.

    A well-formed file is read by numpy in one go; anything else (ragged rows, words, trailing
    commas) goes through the line-by-line reader, which pads ragged rows and names a bad line.
    """
    check_readable_file(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty file: the careful reader below says so
            fast = np.loadtxt(path, delimiter=",", ndmin=2, dtype=float)
        if fast.size and fast.shape[1] >= min_columns and np.isfinite(fast[:, :min_columns]).all():
            return fast
    except (ValueError, UnicodeDecodeError):
        pass
    except OSError as exc:
        raise SequenceError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return _read_rows_line_by_line(path, min_columns)


def _read_rows_line_by_line(path: Path, min_columns: int) -> np.ndarray:
    rows: list[list[float]] = []
    width = None
    for lineno, line in enumerate(read_text(path).splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        try:
            values = [float(v) for v in line.replace(" ", "").split(",") if v != ""]
        except ValueError:
            raise SequenceError(f"{path}:{lineno}: not a row of numbers: {line[:60]!r}") from None
        if len(values) < min_columns:
            raise SequenceError(f"{path}:{lineno}: expected at least {min_columns} columns, found {len(values)}")
        if not all(np.isfinite(values[:min_columns])):
            raise SequenceError(f"{path}:{lineno}: NaN or infinite value: {line[:60]!r}")
        if width is None:
            width = len(values)
        values = (values + [-1.0] * width)[:width]
        rows.append(values)
    return np.array(rows, float).reshape(-1, width or min_columns)


def read_seqinfo(folder: Path) -> SequenceInfo | None:
    """``seqinfo.ini`` of a sequence folder (None if absent), with its optional ``camera.json``."""
    ini = folder / "seqinfo.ini"
    if not ini.exists():
        return None
    cp = configparser.ConfigParser()
    try:
        cp.read(ini)
        s = cp["Sequence"]
        info = SequenceInfo(
            name=s.get("name", folder.name), fps=float(s.get("frameRate", "30")),
            width=int(s.get("imWidth", "0")), height=int(s.get("imHeight", "0")), length=int(s["seqLength"]),
        )
    except (KeyError, ValueError, configparser.Error) as exc:
        raise SequenceError(f"{ini}: malformed seqinfo ({exc})") from None
    if not (math.isfinite(info.fps) and info.fps > 0) or not 1 <= info.length <= MAX_FRAMES or not (0 <= info.width <= MAX_SIDE and 0 <= info.height <= MAX_SIDE):
        raise SequenceError(f"{ini}: frameRate={info.fps:g}, seqLength={info.length}, imWidth={info.width}, imHeight={info.height}: "
                            f"frameRate must be positive, seqLength 1 to {MAX_FRAMES:,} and the image at most {MAX_SIDE} pixels a side")
    cam_file, cam_para = folder / "camera.json", folder / CAM_PARA
    if cam_file.exists():
        info = SequenceInfo(info.name, info.fps, info.width, info.height, info.length, camera_from_json(cam_file))
    elif cam_para.exists():
        info = SequenceInfo(info.name, info.fps, info.width, info.height, info.length, camera_from_cam_para(cam_para, info.width, info.height))
    return info


def gt_layout(gt_file: Path) -> str | None:
    """``MOT15`` (10 columns: ..., conf, x, y, z) or ``MOT17`` (9: ..., consider, class, visibility) ground truth; None without rows."""
    try:
        first = next((line for line in Path(gt_file).read_text(encoding="utf-8", errors="replace").splitlines() if line.strip()), None)
    except OSError:
        return None
    if first is None:
        return None
    return "MOT17" if len(first.split(",")) == 9 else "MOT15"


def write_seqinfo(folder: Path, info: SequenceInfo, im_dir: str = "img1", im_ext: str = ".jpg") -> None:
    """``seqinfo.ini`` named after its folder, as MOTChallenge does (so an exported scene is not mistaken for its source)."""
    (folder / "seqinfo.ini").write_text(
        "[Sequence]\n"
        f"name={Path(folder).resolve().name}\nimDir={im_dir}\nframeRate={info.fps:g}\nseqLength={info.length}\n"
        f"imWidth={info.width}\nimHeight={info.height}\nimExt={im_ext}\n"
    )


def write_sequence(source: Source, folder: Path, progress: Iterable | None = None) -> SequenceInfo:
    """Write a source as a MOTChallenge folder: seqinfo, img1/, depth/ (uint16 mm PNG), det/, gt/;
    for a moving camera also its poses and its exact image motion (``gmc.txt``, as an affine)."""
    info = source.info
    for sub in ("img1", "depth", "det", "gt"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    write_seqinfo(folder, info)
    if info.camera is not None:
        (folder / "camera.json").write_text(json.dumps(camera_to_json(info.camera), indent=2))
    det_lines, gt_lines, world_lines, pose_lines, gmc_lines = [], [], [], [], []
    frames = source.frames() if progress is None else progress
    exact_motion = getattr(source, "exact_image_motion", None)
    for fr in frames:
        if fr.camera_to_world is not None:
            pose_lines.append(" ".join(f"{v:.9f}" for v in fr.camera_to_world[:3].ravel()))
        if exact_motion is not None:
            A = exact_motion(fr.index)
            gmc_lines.append(f"{fr.index - 1}\t" + "\t".join(f"{v:.6f}" for v in A.ravel()))
        name = f"{fr.index:06d}"
        if fr.image is not None:
            cv2.imwrite(str(folder / "img1" / f"{name}.jpg"), cv2.cvtColor(fr.image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
        if fr.depth is not None:
            mm = np.clip(np.round(fr.depth * 1000.0), 0, 65535).astype(np.uint16)
            cv2.imwrite(str(folder / "depth" / f"{name}.png"), mm)
        for d in fr.detections:
            det_lines.append(f"{fr.index},-1,{d[0]:.2f},{d[1]:.2f},{d[2] - d[0]:.2f},{d[3] - d[1]:.2f},{d[4]:.3f},-1,-1,-1")
        if fr.truth is not None:
            t = fr.truth
            for k, (i, b, v) in enumerate(zip(t.ids, t.boxes, t.visibility)):
                gt_lines.append(f"{fr.index},{int(i)},{b[0]:.2f},{b[1]:.2f},{b[2] - b[0]:.2f},{b[3] - b[1]:.2f},1,1,{v:.3f}")
                if t.centres_cam is not None:
                    c = t.centres_cam[k]
                    world_lines.append(f"{fr.index},{int(i)},{c[0]:.3f},{c[1]:.3f},{c[2]:.3f}")
    (folder / "det" / "det.txt").write_text("\n".join(det_lines) + "\n")
    (folder / "gt" / "gt.txt").write_text("\n".join(gt_lines) + "\n")
    if world_lines:
        (folder / "gt" / "gt_camera3d.txt").write_text("\n".join(world_lines) + "\n")
    if pose_lines:
        (folder / POSES_FILE).write_text("\n".join(pose_lines) + "\n")
    if gmc_lines:
        (folder / GMC_FILE).write_text("\n".join(gmc_lines) + "\n")
    return info


#: MOT16+ ground-truth classes TrackEval treats as distractors: person on vehicle, static person,
#: distractor, reflection (MOT20 adds non-MOT vehicle)
DISTRACTOR_CLASSES = (2, 7, 8, 12)
DISTRACTOR_CLASSES_MOT20 = DISTRACTOR_CLASSES + (6,)


def _xyxy(rows: np.ndarray) -> np.ndarray:
    """``[x1, y1, x2, y2]`` of MOTChallenge rows (``frame, id, x, y, w, h, ...``)."""
    return np.stack([rows[:, 2], rows[:, 3], rows[:, 2] + rows[:, 4], rows[:, 3] + rows[:, 5]], axis=1)


class MOTSequence:
    """A MOTChallenge sequence folder as a source: ``det/det.txt`` and/or ``img1/``, optional ``gt/``, ``depth/``."""

    def __init__(self, folder: Path, min_score: float = -np.inf) -> None:
        self.folder = Path(folder)
        det_file = self.folder / "det" / "det.txt"
        self.img_dir, self.depth_dir = self.folder / "img1", self.folder / "depth"
        self.has_detections = det_file.exists()
        self.has_images = self.img_dir.is_dir() and any(self.img_dir.iterdir())
        if not self.has_detections and not self.has_images:
            raise SequenceError(f"{self.folder}: neither det/det.txt nor img1/ frames (a MOTChallenge sequence needs one)")
        dets = read_rows(det_file, 7) if self.has_detections else np.empty((0, 10))
        if self.has_detections:
            check_table(det_file, dets, slice(2, 6))
            bad = (dets[:, 4] <= 0) | (dets[:, 5] <= 0)
            if bad.any():
                raise SequenceError(f"{det_file}: row {int(np.flatnonzero(bad)[0]) + 1} has zero or negative width/height")
        info = read_seqinfo(self.folder)
        last = int(dets[:, 0].max()) if len(dets) else 0
        if info is None:
            n_img = len(list(self.img_dir.glob("*.jpg"))) if self.has_images else 0
            w = h = 0
            if self.has_images:
                first = cv2.imread(str(sorted(self.img_dir.glob("*.jpg"))[0]))
                h, w = first.shape[:2] if first is not None else (0, 0)
            info = SequenceInfo(self.folder.name, 30.0, w, h, max(last, n_img))
        self.info = info
        #: what a run should say about the input before it starts (rows it will not use)
        self.notes: list[str] = []
        outside = (dets[:, 0] < 1) | (dets[:, 0] > info.length)
        if outside.any():
            self.notes.append(f"{det_file}: {int(outside.sum()):,} rows lie outside frames 1..{info.length} "
                              f"(seqinfo.ini's seqLength) and are not tracked; the first is row {int(np.flatnonzero(outside)[0]) + 1}")
        self._dets = FrameRows(dets[dets[:, 6] >= min_score])
        gt_file = self.folder / "gt" / "gt.txt"
        self._gt = read_rows(gt_file, 7) if gt_file.exists() else None  # frame, id, box and the "consider" flag
        if self._gt is not None:
            check_table(gt_file, self._gt, slice(2, 6))
        if self._gt is not None and not len(self._gt):  # (an empty one used to fail on its first frame)
            raise SequenceError(f"{gt_file}: holds no rows (a sequence without ground truth has no gt/gt.txt)")
        self._gt_of = FrameRows(self._gt) if self._gt is not None else None
        gmc = self.folder / GMC_FILE
        self.image_motion = read_image_motion(gmc, info.length) if gmc.exists() else {}
        self._every_motion = all(k in self.image_motion for k in range(1, info.length + 1))
        poses = self.folder / POSES_FILE
        self.poses = read_poses(poses) if poses.exists() else None
        if self.poses is not None:
            if len(self.poses) < info.length:
                raise SequenceError(f"{poses}: {len(self.poses)} poses for {info.length} frames")
            self.info = dataclasses.replace(self.info, camera_moves=True)

    @property
    def offers(self) -> Offers:
        sensor = self.depth_dir.is_dir() and any(self.depth_dir.iterdir())
        return Offers(detections=self.has_detections, images=self.has_images, depth="sensor" if sensor else "geometry",
                      truth=self._gt is not None, image_motion=self._every_motion)

    def _gt_frame(self, k: int) -> GroundTruth | None:
        if self._gt is None:
            return None
        g = self._gt_of.rows(k)
        mot16 = g.shape[1] == 9  # MOT16+ rows: ..., consider flag, class, visibility (MOT15: ..., conf, X, Y, Z)
        annotated = distractor = None
        if mot16:
            annotated = _xyxy(g)
            distractor = np.isin(g[:, 7], DISTRACTOR_CLASSES_MOT20 if self.info.name.startswith("MOT20") else DISTRACTOR_CLASSES)
            g = g[(g[:, 6] != 0) & (g[:, 7] == 1)]
        else:
            g = g[g[:, 6] != 0]  # zero-marked rows are not people to find (TrackEval drops them too)
        vis = g[:, 8] if mot16 else np.ones(len(g))
        return GroundTruth(g[:, 1].astype(np.int64), _xyxy(g), vis, annotated_boxes=annotated, annotated_distractor=distractor)

    def _image(self, k: int) -> tuple[np.ndarray | None, bytes | None]:
        if not self.has_images:
            return None, None
        path = self.img_dir / f"{k:06d}.jpg"
        if not path.exists():
            raise SequenceError(f"{path}: frame {k} is missing from img1/")
        data = path.read_bytes()
        bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise SequenceError(f"{path}: unreadable image (frame {k})")
        if self.info.width and (bgr.shape[1], bgr.shape[0]) != (self.info.width, self.info.height):
            raise SequenceError(
                f"{path}: image is {bgr.shape[1]}x{bgr.shape[0]} but seqinfo.ini says {self.info.width}x{self.info.height} (frame {k})"
            )
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), data

    def _depth(self, k: int) -> np.ndarray | None:
        png, npy = self.depth_dir / f"{k:06d}.png", self.depth_dir / f"{k:06d}.npy"
        if png.exists():
            mm = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
            if mm is None or mm.dtype != np.uint16 or mm.ndim != 2:
                raise SequenceError(f"{png}: not a single-channel 16-bit depth PNG in millimetres (frame {k})")
            return self._sized(png, mm, k).astype(np.float32) / 1000.0
        if npy.exists():
            try:
                d = np.load(npy)
            except ValueError as exc:
                raise SequenceError(f"{npy}: unreadable depth array ({exc}) (frame {k})") from None
            if d.ndim != 2:
                raise SequenceError(f"{npy}: depth must be a 2D array in metres, got shape {d.shape} (frame {k})")
            return self._sized(npy, d, k).astype(np.float32)
        return None

    def _sized(self, path: Path, depth: np.ndarray, k: int) -> np.ndarray:
        """``depth`` if it is the image's size (a smaller map would place every box off it, silently)."""
        if self.info.width and depth.shape != (self.info.height, self.info.width):
            raise SequenceError(f"{path}: depth map is {depth.shape[1]}x{depth.shape[0]} but seqinfo.ini says "
                                f"{self.info.width}x{self.info.height} (frame {k})")
        return depth

    def frames(self, needs: FrameNeeds = EVERYTHING) -> Iterator[Frame]:
        """Each frame's detections and truth; its JPEG and depth map are read only where ``needs`` asks."""
        for k in range(1, self.info.length + 1):
            d = self._dets.rows(k)
            boxes = np.stack([d[:, 2], d[:, 3], d[:, 2] + d[:, 4], d[:, 3] + d[:, 5], d[:, 6]], axis=1)
            image, jpeg = self._image(k) if needs.images else (None, None)
            depth = self._depth(k) if needs.depth else None
            yield Frame(index=k, detections=boxes, image=image, image_jpeg=jpeg, depth=depth, truth=self._gt_frame(k),
                        image_motion=self.image_motion.get(k), camera_to_world=None if self.poses is None else self.poses[k - 1])


def is_sequence_folder(path: Path) -> bool:
    return path.is_dir() and ((path / "det" / "det.txt").exists() or (path / "img1").is_dir() or (path / "seqinfo.ini").exists())
