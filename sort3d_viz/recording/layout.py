"""Where everything lives in a recording, and the default blueprint that arranges it.

``world`` holds the 3D scene; ``world/camera`` is the camera pose; ``world/camera/image`` is its
pinhole, under which the 2D entities live; ``world/camera/scene`` holds 3D entities expressed in
the camera frame. Association tables, statistics and the lifecycle log sit beside ``world``.
"""

from __future__ import annotations

import rerun.blueprint as rrb

WORLD = "world"
CAMERA = "world/camera"
IMAGE = "world/camera/image"
RGB = f"{IMAGE}/rgb"
DEPTH = f"{IMAGE}/depth"
DETECTIONS_2D = f"{IMAGE}/detections"
TRACKS_2D = f"{IMAGE}/tracks"
PREDICTIONS_2D = f"{IMAGE}/predictions"
COVARIANCE_2D = f"{IMAGE}/covariance"
MATCHES_2D = f"{IMAGE}/matches"
TRAJECTORIES_2D = f"{IMAGE}/trajectories"
TRUTH_2D = f"{IMAGE}/truth"
SCENE = "world/camera/scene"
DETECTIONS_3D = f"{SCENE}/detections"
TRACKS_3D = f"{SCENE}/tracks"
PREDICTIONS_3D = f"{SCENE}/predictions"
COVARIANCE_3D = f"{SCENE}/covariance"
MATCHES_3D = f"{SCENE}/matches"
TRAJECTORIES_3D = f"{SCENE}/trajectories"
ASSOCIATION = "association"
COST_TABLE = f"{ASSOCIATION}/cost"
STATS = "stats"
EVENTS = "events"
STAT_NAMES = ("tracks_alive", "detections", "matches", "births", "deaths")


def blueprint(tracker: str, z_up: bool = True) -> rrb.Blueprint:
    """Camera and depth views on the left, 3D in the middle, decisions and statistics on the right.

    The 3D eye starts behind and above the camera, looking over the scene it sees.
    """
    if z_up:
        eye = rrb.EyeControls3D(position=(0.0, -6.0, 6.0), look_target=(0.0, 10.0, 0.0), eye_up=(0.0, 0.0, 1.0))
    else:
        eye = rrb.EyeControls3D(position=(0.0, -6.0, -6.0), look_target=(0.0, 0.0, 10.0), eye_up=(0.0, -1.0, 0.0))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="Camera", origin=IMAGE, contents=["$origin/**", f"- {DEPTH}"]),
                rrb.Spatial2DView(name="Depth (m)", origin=IMAGE, contents=[DEPTH, TRACKS_2D, DETECTIONS_2D]),
            ),
            rrb.Spatial3DView(name=f"3D ({tracker})", origin=WORLD, contents=["$origin/**", f"- {DEPTH}", f"- {RGB}"], eye_controls=eye),
            rrb.Vertical(
                rrb.TextDocumentView(name="Cost matrix", origin=COST_TABLE),
                rrb.TimeSeriesView(name="Tracks", origin=STATS),
                rrb.TextLogView(name="Lifecycle", origin=EVENTS),
            ),
            column_shares=[2, 2, 1.3],
        ),
        rrb.TimePanel(state="expanded"),
        collapse_panels=True,
    )
