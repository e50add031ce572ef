"""Where everything lives in a recording, and the default blueprint that arranges it.

``world`` holds the 3D scene; ``world/camera`` is the camera pose; ``world/camera/image`` is its
pinhole, under which the 2D entities live; ``world/camera/scene`` holds 3D entities expressed in
the camera frame, which the top view sees from above. Association tables, statistics and the lifecycle
log sit beside ``world``.
"""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

from ..events import EVENT_KINDS
from .track_stats import HISTORY_COLOURS, SERIES_NAMES, TRACK_STATS

WORLD = "world"
CAMERA = "world/camera"
CAMERA_PATH = "world/camera_path"  #: where a moving camera went, in the world
IMAGE = "world/camera/image"
RGB = f"{IMAGE}/rgb"
DEPTH = f"{IMAGE}/depth"
DETECTIONS_2D = f"{IMAGE}/detections"
TRACKS_2D = f"{IMAGE}/tracks"
FILLED_2D = f"{TRACKS_2D}/filled"  #: ``run --interpolate``: boxes filled into gaps after the run, not tracked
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
FEET_3D = f"{SCENE}/feet"  #: where the tracker placed each detection (its foot point on the ground, or its 3D point)
DETECTION_NOISE_3D = f"{SCENE}/detection_noise"  #: the 95 % ellipsoid of each placed detection no track took
#: the metric gate of each prediction the first stage did not match: a detection inside passes it (at the noise it would have there)
GATES_3D = f"{SCENE}/gates"
FIELD_OF_VIEW = f"{SCENE}/field_of_view"  #: the image's edges on the camera's horizontal plane
#: drawn in the top view only (the 3D view would drown in them)
TOP_ONLY = (DETECTION_NOISE_3D, GATES_3D, FIELD_OF_VIEW)
MARKERS_2D = f"{IMAGE}/event_markers"
MARKERS_3D = f"{SCENE}/event_markers"
ASSOCIATION = "association"
COST_TABLE = f"{ASSOCIATION}/cost"
STATS = "stats"
LIFECYCLE = "lifecycle"
EVENTS = "events"
EVENT_LIST = f"{EVENTS}/list"
EVENT_COMPARE = f"{EVENTS}/compare"
EVENT_NOW = "why"  #: Markdown: the events whose markers are on screen, each with its whole cause
RUN_FACTS = f"{EVENTS}/run"  #: static per lane: the tracker's name and how many frames had ground truth
SUMMARY = "summary"
STAT_NAMES = ("tracks_alive", "detections", "matches", "births", "deaths")
EVENT_COUNTERS = tuple(k for k in EVENT_KINDS if k != "switch_avoided_by_other")  #: counted frame by frame (a lane's own)
EVENT_STATS = "event_counts"  #: the running event counters live here, beside ``STATS``

#: One colour per plotted series, far apart in hue; the event colours match their markers.
SERIES_COLOURS = {
    "tracks_alive": (240, 240, 240), "detections": (150, 150, 150), "matches": (60, 200, 90),
    "births": (70, 170, 255), "deaths": (255, 150, 40),
    "id_switch": (255, 40, 40), "fragmentation": (200, 80, 255), "lost": (255, 160, 0),
    "recovered": (60, 220, 90), "occlusion": (120, 160, 255),
}
#: marker colours, most telling event first (that order names a person's marker when several are on screen)
MARKER_COLOURS = {k: SERIES_COLOURS[k] for k in ("id_switch", "lost", "recovered", "occlusion")}

#: Events log columns: the frame and the whole line (entity path, level and the time column hidden).
_LOG_COLUMNS = rrb.archetypes.TextLogColumns(
    timeline_columns=[rrb.encodings.TimelineColumn("frame"), rrb.encodings.TimelineColumn("time", visible=False)],
    text_log_columns=[rrb.encodings.TextLogColumn("Body")],
)


LANES = "lanes"  #: comparison runs: ``world/camera/image/lanes/<tracker>/…`` (never clashes with ``depth``, ``rgb``)
#: Lines of the lanes in plots that show several: one colour per lane.
LANE_COLOURS = ((255, 40, 40), (70, 170, 255), (60, 200, 90), (255, 160, 0), (200, 80, 255))

#: Entities every lane shares: the camera, its pinhole, the frames and depth maps (stored once).
SHARED = (WORLD, CAMERA, CAMERA_PATH, IMAGE, RGB, DEPTH)


def lane_path(lane: str, path: str) -> str:
    """Where a lane's entity lives: at the top in single runs; in comparison runs 2D and 3D entities
    sit in the lane's own folder under the shared camera (``world/camera/image/lanes/<lane>/tracks``), so
    every lane draws over the same stored frames, and the rest under ``<lane>/``."""
    if not lane or path in SHARED:
        return path
    for root in (IMAGE, SCENE):
        if path.startswith(root + "/"):
            return f"{root}/{LANES}/{lane}/{path[len(root) + 1:]}"
    return f"{lane}/{path}"


#: an eye's position and the point it looks at
Eye = tuple[tuple[float, float, float], tuple[float, float, float]]


def _eye(z_up: bool, eye: Eye | None = None) -> rrb.EyeControls3D:
    """The 3D eye starts behind and above the camera, looking over the scene it sees; once the first people
    are placed, at ``eye`` (behind and above them)."""
    up = (0.0, 0.0, 1.0) if z_up else (0.0, -1.0, 0.0)
    if eye is not None:
        return rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=up)
    if z_up:
        return rrb.EyeControls3D(position=(0.0, -6.0, 6.0), look_target=(0.0, 10.0, 0.0), eye_up=up)
    return rrb.EyeControls3D(position=(0.0, -6.0, -6.0), look_target=(0.0, 0.0, 10.0), eye_up=up)


#: an eye's position, the point it looks at and the direction up the screen
TopEye = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def _top_view(name: str, contents: list[str], z_up: bool, eye: TopEye | None) -> rrb.Spatial3DView:
    """The people from straight above (the camera's forward up the screen), once they are placed at ``eye``: in the
    camera frame without a ground (looking down its y axis), in the z-up world with one (looking down its z axis)."""
    if eye is None and not z_up:
        eye = ((0.0, -25.0, 10.0), (0.0, 0.0, 10.0), (0.0, 0.0, 1.0))
    controls = None if eye is None else rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=eye[2])
    return rrb.Spatial3DView(name=name, origin=WORLD if z_up else SCENE, contents=contents, eye_controls=controls)


def _image_bounds(size: tuple[int, int] | None) -> rrb.VisualBounds2D | None:
    """The whole image, so a view without frames is sized to the camera and not cropped to the boxes."""
    return rrb.VisualBounds2D(x_range=[0, size[0]], y_range=[0, size[1]]) if size else None


def _plots(prefix: str = "") -> list[rrb.TimeSeriesView]:
    """Counts per frame, and the running event counts, each with a small legend in a corner."""
    return [
        rrb.TimeSeriesView(name="Tracks", origin=lane_path(prefix, STATS), plot_legend=rrb.PlotLegend("LeftTop")),
        rrb.TimeSeriesView(name="Event counts", origin=lane_path(prefix, EVENT_STATS), plot_legend=rrb.PlotLegend("LeftTop")),
    ]


def _inspector(prefix: str = "", name: str = "Track inspector") -> rrb.TimeSeriesView:
    """Every track's history (``track_stats/<id>``), its series named and coloured once for all tracks: select
    a track's line (or its entity in the streams) to read when it slowed, left its gate, coasted or grew uncertain."""
    return rrb.TimeSeriesView(name=name, origin=lane_path(prefix, TRACK_STATS), plot_legend=rrb.PlotLegend("LeftTop"),
                              defaults=[rr.SeriesLines(names=SERIES_NAMES, colors=HISTORY_COLOURS)])


def blueprint(tracker: str, z_up: bool = True, image_size: tuple[int, int] | None = None, depth_view: bool = True, fps: float = 30.0,
              eye: Eye | None = None, top_eye: TopEye | None = None) -> rrb.Blueprint:
    """Camera (and depth) on the left, 3D over the top view in the middle; on the right the cost matrix, the whole
    cause of the events on screen, and the logs and plots as tabs. ``depth_view=False`` leaves out an empty depth view."""
    left = [rrb.Spatial2DView(name="Camera", origin=IMAGE, contents=["$origin/**", f"- {DEPTH}"], visual_bounds=_image_bounds(image_size))]
    if depth_view:
        left.append(rrb.Spatial2DView(name="Depth (m)", origin=IMAGE, contents=[DEPTH, TRACKS_2D, DETECTIONS_2D, MARKERS_2D], visual_bounds=_image_bounds(image_size)))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*left),
            rrb.Vertical(
                rrb.Spatial3DView(name=f"3D ({tracker})", origin=WORLD, contents=["$origin/**", f"- {DEPTH}", f"- {RGB}", *(f"- {p}" for p in TOP_ONLY)],
                                  eye_controls=_eye(z_up, eye)),
                _top_view("Top view (m)", [f"{SCENE}/**"], z_up, top_eye),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.TextDocumentView(name="Cost matrix", origin=COST_TABLE),
                rrb.TextDocumentView(name="Why (events on screen)", origin=EVENT_NOW),
                rrb.Tabs(
                    rrb.TextLogView(name="Events", origin=EVENTS, columns=_LOG_COLUMNS),
                    *_plots(),
                    _inspector(),
                    rrb.TextLogView(name="Lifecycle", origin=LIFECYCLE, columns=_LOG_COLUMNS),
                ),
                row_shares=[4, 2, 3],
            ),
            column_shares=[2, 2, 1.5],
        ),
        rrb.TimePanel(state="collapsed", timeline="frame", play_state="paused", fps=fps),
        collapse_panels=True,
    )


def comparison_blueprint(trackers: list[str], z_up: bool = True, image_size: tuple[int, int] | None = None, fps: float = 30.0,
                         eye: Eye | None = None, top_eye: TopEye | None = None) -> rrb.Blueprint:
    """One column per tracker (camera, 3D, why/events/cost matrix) at the same frame, and the summary."""
    columns = []
    for t in trackers:
        own_2d, own_3d = f"{IMAGE}/{LANES}/{t}/**", f"{SCENE}/{LANES}/{t}/**"
        columns.append(
            rrb.Vertical(
                rrb.Spatial2DView(name=f"{t}: camera", origin=IMAGE, contents=[RGB, own_2d], visual_bounds=_image_bounds(image_size)),
                rrb.Tabs(
                    rrb.Spatial3DView(name=f"{t}: 3D", origin=WORLD, contents=[WORLD, CAMERA, IMAGE, CAMERA_PATH, own_2d, own_3d,
                                                                             *(f"- {lane_path(t, p)}" for p in TOP_ONLY)], eye_controls=_eye(z_up, eye)),
                    _top_view(f"{t}: top view (m)", [own_3d], z_up, top_eye),
                ),
                rrb.Tabs(
                    rrb.TextDocumentView(name=f"{t}: why", origin=lane_path(t, EVENT_NOW)),
                    rrb.TextLogView(name=f"{t}: events", origin=lane_path(t, EVENTS), columns=_LOG_COLUMNS),
                    rrb.TextDocumentView(name=f"{t}: cost matrix", origin=lane_path(t, COST_TABLE)),
                    rrb.TextLogView(name=f"{t}: lifecycle", origin=lane_path(t, LIFECYCLE), columns=_LOG_COLUMNS),
                    _inspector(t, f"{t}: track inspector"),
                ),
                row_shares=[3, 3, 2],
            )
        )
    columns.append(
        rrb.Vertical(
            rrb.TextDocumentView(name="Summary", origin=SUMMARY),
            rrb.TimeSeriesView(name="ID switches", origin="/", contents=[f"{lane_path(t, EVENT_STATS)}/id_switch" for t in trackers], plot_legend=rrb.PlotLegend("LeftTop")),
        )
    )
    return rrb.Blueprint(rrb.Horizontal(*columns), rrb.TimePanel(state="collapsed", timeline="frame", play_state="paused", fps=fps), collapse_panels=True)
