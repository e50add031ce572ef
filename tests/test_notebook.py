"""``sort3d_viz.show``: the example notebook executed headless in a real Jupyter kernel opens the recording in Rerun's widget."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WIDGET = "application/vnd.jupyter.widget-view+json"


def test_the_example_notebook_shows_the_recording_in_a_viewer_widget(tmp_path):
    pytest.importorskip("rerun_notebook", reason="the [notebook] extra")
    nbformat = pytest.importorskip("nbformat", reason="needs nbclient and ipykernel")
    nbclient = pytest.importorskip("nbclient", reason="needs nbclient and ipykernel")
    pytest.importorskip("ipykernel", reason="needs ipykernel")
    nb = nbformat.read(ROOT / "examples" / "show_recording.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    assert (tmp_path / "crossing.rrd").stat().st_size > 100_000
    shown = nb.cells[-1].outputs
    assert not [o for o in shown if o.output_type == "error"], shown
    views = [o for o in shown if WIDGET in o.get("data", {})]
    assert views, shown  # the cell's value is a widget the notebook draws
    # ... and that widget is Rerun's viewer, sized as asked (its model, as the kernel registered it)
    state = nb.metadata["widgets"]["application/vnd.jupyter.widget-state+json"]["state"][views[0]["data"][WIDGET]["model_id"]]["state"]
    assert state["_anywidget_id"] == "rerun_notebook.Viewer" and state["_height"] == 720 and state["_url"] is None


def test_show_names_a_missing_recording(tmp_path):
    import sort3d_viz

    with pytest.raises(FileNotFoundError, match="no-such.rrd: no such recording"):
        sort3d_viz.show(tmp_path / "no-such.rrd")
