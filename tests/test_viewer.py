"""The real Rerun viewer, headless, opens our recordings and none of its views reports a problem.

Needs a Vulkan driver (Debian: mesa-vulkan-drivers, which .ci/run installs); skipped without one.
"""

import time

import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app


@pytest.fixture
def viewer(headless_viewer):
    return headless_viewer.client


@pytest.mark.parametrize("trackers", ["depth", "sort2d,depth"])
def test_views_open_without_reports(viewer, tmp_path, trackers):
    out = tmp_path / "v.rrd"
    assert CliRunner().invoke(app, ["run", "-t", trackers, "-o", str(out)]).exit_code == 0
    viewer.open(str(out))
    viewer.set_time("frame", sequence=63, play_state="paused")
    time.sleep(2)
    png = viewer.take_screenshot()
    assert png[:4] == b"\x89PNG" and len(png) > 50_000
    state = viewer.get_state()
    names = {v.name for v in state.views}
    expected = ({"Camera", "Depth (m)", "3D (depth)", "Top view (m)", "Cost matrix", "Tracks", "Track inspector", "Events", "Lifecycle"}
                if trackers == "depth" else {"Summary", "sort2d: camera", "depth: 3D", "depth: top view (m)", "sort2d: track inspector"})
    assert expected <= names
    problems = [(v.name, r) for v in state.views for r in v.reports]
    assert problems == []
    errors = [e for e in viewer.get_logs() if e.level == "ERROR"]
    assert errors == []


def test_a_run_without_depth_maps_has_no_empty_depth_view(viewer, tmp_path, shared):
    det = shared("data", "KITTI", "tracking", "training", "det_pointrcnn_Pedestrian", "0001.txt")
    out = tmp_path / "k.rrd"
    assert CliRunner().invoke(app, ["run", str(det), "-o", str(out)]).exit_code == 0
    viewer.open(str(out))
    viewer.set_time("frame", sequence=50, play_state="paused")
    time.sleep(2)
    names = {v.name for v in viewer.get_state().views}
    assert {"Camera", "3D (depth)", "Cost matrix", "Why (events on screen)"} <= names
    assert "Depth (m)" not in names
