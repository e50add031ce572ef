"""Where everything lives in a recording, and the default blueprint that arranges it.

``world`` holds the 3D scene; ``world/camera`` is the camera pose; ``world/camera/image`` is its
pinhole, under which the 2D entities live; ``world/camera/scene`` holds 3D entities expressed in
the camera frame. Association tables, statistics and the lifecycle log sit beside ``world``.
"""

from __future__ import annotations

import rerun.blueprint as rrb

WORLD = "world"
CAMERA = "world/camera"
CAMERA_PATH = "world/camera_path"  #: where a moving camera went, in the world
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
TRUTH_3D = f"{SCENE}/truth"
MARKERS_2D = f"{IMAGE}/event_markers"
MARKERS_3D = f"{SCENE}/event_markers"
ASSOCIATION = "association"
COST_TABLE = f"{ASSOCIATION}/cost"
STATS = "stats"
LIFECYCLE = "lifecycle"
EVENTS = "events"
EVENT_LIST = f"{EVENTS}/list"
EVENT_COMPARE = f"{EVENTS}/compare"
RUN_FACTS = f"{EVENTS}/run"  #: static per lane: the tracker's name and how many frames had ground truth
SUMMARY = "summary"
STAT_NAMES = ("tracks_alive", "detections", "matches", "births", "deaths")
EVENT_COUNTERS = ("id_switch", "fragmentation", "lost", "recovered", "occlusion")


def lane_path(lane: str, path: str) -> str:
    """An entity path inside a tracker's own root (comparison runs), or at the top (single runs)."""
    return f"{lane}/{path}" if lane else path


def _eye(z_up: bool) -> rrb.EyeControls3D:
    """The 3D eye starts behind and above the camera, looking over the scene it sees."""
    if z_up:
        return rrb.EyeControls3D(position=(0.0, -6.0, 6.0), look_target=(0.0, 10.0, 0.0), eye_up=(0.0, 0.0, 1.0))
    return rrb.EyeControls3D(position=(0.0, -6.0, -6.0), look_target=(0.0, 0.0, 10.0), eye_up=(0.0, -1.0, 0.0))


def blueprint(tracker: str, z_up: bool = True) -> rrb.Blueprint:
    """Camera and depth views on the left, 3D in the middle, decisions and statistics on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="Camera", origin=IMAGE, contents=["$origin/**", f"- {DEPTH}"]),
                rrb.Spatial2DView(name="Depth (m)", origin=IMAGE, contents=[DEPTH, TRACKS_2D, DETECTIONS_2D, MARKERS_2D]),
            ),
            rrb.Spatial3DView(name=f"3D ({tracker})", origin=WORLD, contents=["$origin/**", f"- {DEPTH}", f"- {RGB}"], eye_controls=_eye(z_up)),
            rrb.Vertical(
                rrb.TextDocumentView(name="Cost matrix", origin=COST_TABLE),
                rrb.TimeSeriesView(name="Tracks", origin=STATS),
                rrb.Tabs(
                    rrb.TextLogView(name="Events", origin=EVENTS),
                    rrb.TextLogView(name="Lifecycle", origin=LIFECYCLE),
                ),
            ),
            column_shares=[2, 2, 1.3],
        ),
        rrb.TimePanel(state="expanded", timeline="frame", play_state="paused"),
        collapse_panels=True,
    )


def comparison_blueprint(trackers: list[str], z_up: bool = True) -> rrb.Blueprint:
    """One column per tracker (camera, 3D, cost matrix, events) at the same frame, and the summary."""
    columns = []
    for t in trackers:
        columns.append(
            rrb.Vertical(
                rrb.Spatial2DView(name=f"{t}: camera", origin=lane_path(t, IMAGE), contents=["$origin/**", f"- {lane_path(t, DEPTH)}"]),
                rrb.Spatial3DView(name=f"{t}: 3D", origin=lane_path(t, WORLD), contents=["$origin/**", f"- {lane_path(t, DEPTH)}", f"- {lane_path(t, RGB)}"], eye_controls=_eye(z_up)),
                rrb.Tabs(
                    rrb.TextLogView(name=f"{t}: events", origin=lane_path(t, EVENTS)),
                    rrb.TextDocumentView(name=f"{t}: cost matrix", origin=lane_path(t, COST_TABLE)),
                    rrb.TextLogView(name=f"{t}: lifecycle", origin=lane_path(t, LIFECYCLE)),
                ),
                row_shares=[3, 3, 2],
            )
        )
    columns.append(
        rrb.Vertical(
            rrb.TextDocumentView(name="Summary", origin=SUMMARY),
            rrb.TimeSeriesView(name="ID switches", origin="/", contents=[f"{lane_path(t, STATS)}/id_switch" for t in trackers]),
        )
    )
    return rrb.Blueprint(rrb.Horizontal(*columns), rrb.TimePanel(state="expanded", timeline="frame", play_state="paused"), collapse_panels=True)
