"""What every depth source gives and raises: the estimate per frame, the protocol, the error."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tracker.view import CameraPose, GroundPlane

from ..errors import UserError
from ..camera import PinholeCamera
from ..sources.frames import Frame, FrameNeeds


class DepthError(UserError):
    """Depth that cannot be had or used; the message names the frame or file."""


@dataclass(frozen=True)
class DepthEstimate:
    z_range: np.ndarray  #: (M, 2) ``[z_min, z_max]`` per detection, NaN when unknown
    depth_map: np.ndarray | None = None  #: (H, W) metres, for display
    ground: GroundPlane | None = None  #: the ground plane the depth came from (``geometry``)
    camera: CameraPose | None = None  #: the camera the depth was measured with, placed by its pose when known


class DepthSource(Protocol):
    name: str
    #: relative depth error of this source (std / depth), handed to the depth tracker's noise model
    noise_relative: float
    #: where the depth tracker locates people with this source: ``ground`` (feet) or ``camera`` (3D)
    position: str
    #: what of each frame it reads (the source may leave out the rest)
    needs: FrameNeeds

    def estimate(self, frame: Frame, dets: np.ndarray) -> DepthEstimate: ...


def camera_pose(camera: PinholeCamera | None, frame: Frame) -> CameraPose | None:
    """The frame's camera for the tracker: the sequence's intrinsics, placed by the frame's pose when known."""
    if camera is None:
        return None
    return camera.pose(frame.camera_to_world)
