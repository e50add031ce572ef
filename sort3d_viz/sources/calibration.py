"""Camera calibration beside a sequence: UCMCTrack's ``cam_para.txt``, a ``camera.json``, per-frame poses
and the image motion of ``gmc.txt``, each checked and refused in one line naming the file and line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..camera import PinholeCamera
from ..errors import SequenceError
from .text import MAX_COORDINATE, MAX_SIDE, read_text

#: UCMCTrack's calibration file beside a sequence
CAM_PARA = "cam_para.txt"
#: the image motion between consecutive frames, precomputed from the frames (BoT-SORT / UCMCTrack)
GMC_FILE = "gmc.txt"
#: one camera-to-world pose per frame (12 numbers a line, row-major 3x4), for a moving calibrated camera
POSES_FILE = "camera_poses.txt"


def camera_from_cam_para(path: Path, width: int, height: int) -> PinholeCamera:
    """UCMCTrack's ``cam_para.txt``: ``RotationMatrices`` R, ``TranslationVectors`` T (mm), ``IntrinsicMatrix`` K.

    A world point X (metres, ground z = 0) is seen at ``K (R X + T / 1000)``.
    """
    blocks: dict[str, list[list[float]]] = {}
    rows_of = {"RotationMatrices": 3, "TranslationVectors": 1, "IntrinsicMatrix": 3}
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    i = 0
    while i < len(lines):
        key = lines[i].strip()
        if key in rows_of:
            rows = []
            for j in range(i + 1, i + 1 + rows_of[key]):
                try:
                    values = [float(v) for v in lines[j].split()]
                except (IndexError, ValueError):
                    raise SequenceError(f"{path}:{j + 1}: {key} needs {rows_of[key]} row(s) of 3 numbers") from None
                if len(values) != 3 or not all(np.isfinite(values)):
                    raise SequenceError(f"{path}:{j + 1}: {key} needs rows of 3 finite numbers, found {lines[j].strip()[:40]!r}")
                rows.append(values)
            blocks[key] = rows
            i += 1 + rows_of[key]
            continue
        if key:
            raise SequenceError(f"{path}:{i + 1}: unexpected line {key[:40]!r} (expected RotationMatrices, TranslationVectors or IntrinsicMatrix)")
        i += 1
    missing = [k for k in rows_of if k not in blocks]
    if missing:
        raise SequenceError(f"{path}: no {', '.join(missing)} block")
    R, K = np.array(blocks["RotationMatrices"]), np.array(blocks["IntrinsicMatrix"])
    if not is_rotation(R) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise SequenceError(f"{path}: RotationMatrices is not a rotation or IntrinsicMatrix has no positive focal length")
    if not (width and height):
        width, height = int(round(2 * K[0, 2])), int(round(2 * K[1, 2]))
    return PinholeCamera.from_world_to_camera(K, R, np.array(blocks["TranslationVectors"][0]) / 1000.0, width, height)


def read_image_motion(path: Path, length: int) -> dict[int, np.ndarray]:
    """``gmc.txt`` as BoT-SORT and UCMCTrack ship it: per line ``i a11 a12 a13 a21 a22 a23``, the affine
    carrying the previous frame's pixels into 0-based frame ``i``.

    Returns ``{MOT frame number (i + 1): (2, 3) affine}``.
    """
    out: dict[int, np.ndarray] = {}
    for lineno, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        try:
            index, values = int(parts[0]), [float(v) for v in parts[1:]]
        except ValueError:
            raise SequenceError(f"{path}:{lineno}: not a frame number and 6 numbers: {line.strip()[:60]!r}") from None
        if len(values) != 6 or not all(np.isfinite(values)):
            raise SequenceError(f"{path}:{lineno}: expected a frame number and 6 finite numbers, found {len(values)} values")
        if not 0 <= index < max(length, 1):
            raise SequenceError(f"{path}:{lineno}: frame {index} is outside the sequence (0..{length - 1})")
        A = np.array(values).reshape(2, 3)
        with np.errstate(over="ignore", invalid="ignore"):  # a 1e300 row is refused below, in one line
            scale, shift = float(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]), float(np.abs(A[:, 2]).max())
        if not 0.25 <= scale <= 4.0 or shift > 1e4:  # from one frame to the next: area x4 or /4, 10,000 px at most
            raise SequenceError(f"{path}:{lineno}: not a camera's motion between two frames (area scale {scale:.3g}, shift {shift:.3g} px)")
        out[index + 1] = A
    return out


def camera_to_json(cam: PinholeCamera) -> dict:
    return {
        "fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy, "width": cam.width, "height": cam.height,
        "rotation_world_to_camera": cam.rotation_world_to_camera.tolist(), "centre_world": cam.centre.tolist(),
    }


def camera_from_json(path: Path) -> PinholeCamera:
    """A sequence's ``camera.json``: intrinsics, image size, world-to-camera rotation and the camera's centre,
    checked as ``cam_para.txt`` is (a rotation, positive focal lengths, a size within the limits)."""
    try:
        d = json.loads(read_text(path))
        if not isinstance(d, dict):
            raise SequenceError(f"{path}: not a camera (a JSON object with {', '.join(CAMERA_KEYS)})")
        missing = [k for k in CAMERA_KEYS if k not in d]
        if missing:
            raise SequenceError(f"{path}: no {', '.join(missing)} (a camera needs {', '.join(CAMERA_KEYS)})")
        R, centre = np.array(d["rotation_world_to_camera"], float), np.array(d["centre_world"], float)
        fx, fy, cx, cy = (float(d[k]) for k in ("fx", "fy", "cx", "cy"))
        width, height = int(d["width"]), int(d["height"])
    except SequenceError:
        raise
    except (ValueError, TypeError) as exc:
        raise SequenceError(f"{path}: malformed camera file ({exc})") from None
    if not is_rotation(R) or centre.shape != (3,) or not np.isfinite(centre).all():
        raise SequenceError(f"{path}: rotation_world_to_camera must be a 3x3 rotation and centre_world 3 finite numbers")
    if not (0 < fx < MAX_COORDINATE and 0 < fy < MAX_COORDINATE and abs(cx) < MAX_COORDINATE and abs(cy) < MAX_COORDINATE) \
            or not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        raise SequenceError(f"{path}: fx={fx:g}, fy={fy:g}, width={width}, height={height}: focal lengths must be positive "
                            f"and the image 1 to {MAX_SIDE} pixels a side")
    return PinholeCamera(fx, fy, cx, cy, width, height, R, centre)


#: what a ``camera.json`` holds
CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "rotation_world_to_camera", "centre_world")


def is_rotation(R: np.ndarray) -> bool:
    """Whether ``R`` is a finite 3x3 matrix with determinant 1 (to 5 %, as calibration files write it)."""
    return R.shape == (3, 3) and bool(np.isfinite(R).all()) and abs(np.linalg.det(R) - 1.0) <= 0.05


def read_poses(path: Path) -> np.ndarray:
    """Camera-to-world poses ``(F, 4, 4)``, one per frame: 12 numbers a line, a row-major 3x4 matrix."""
    poses = []
    for lineno, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            raise SequenceError(f"{path}:{lineno}: a pose line needs 12 numbers") from None
        if len(values) != 12 or not all(np.isfinite(values)):
            raise SequenceError(f"{path}:{lineno}: a pose line needs 12 finite numbers, found {len(values)}")
        T = np.eye(4)
        T[:3] = np.reshape(values, (3, 4))
        if not is_rotation(T[:3, :3]):
            raise SequenceError(f"{path}:{lineno}: the rotation part is not a rotation")
        poses.append(T)
    return np.array(poses).reshape(-1, 4, 4)
