"""Outputs never destroy earlier ones: failed runs keep their own file, default names tell runs apart."""

from __future__ import annotations

import shutil

import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.recording import layout as L
from sort3d_viz.recording.readback import component_by_frame

runner = CliRunner()


@pytest.fixture(scope="module")
def no_depth_sequence(tmp_path_factory, scene_folder):
    """A real exported scene with its depth maps removed after frame 30 (``--depth gt`` fails at 31)."""
    folder = tmp_path_factory.mktemp("seq") / "crossing-export"
    scene_folder("crossing", folder)
    for png in sorted((folder / "depth").iterdir())[30:]:
        png.unlink()
    shutil.rmtree(folder / "img1")
    return folder


def test_a_failed_run_keeps_the_earlier_recording_and_its_own_frames(no_depth_sequence, tmp_path):
    out = tmp_path / "run.rrd"
    assert runner.invoke(app, ["run", str(no_depth_sequence), "-o", str(out), "-t", "sort2d", "--depth", "none"]).exit_code == 0
    before = out.read_bytes()
    r = runner.invoke(app, ["run", str(no_depth_sequence), "-o", str(out), "-t", "sort2d", "--depth", "gt"])
    assert r.exit_code == 2
    assert "frame 31" in r.output and "run.failed.rrd" in r.output and "untouched" in r.output
    assert out.read_bytes() == before
    assert max(component_by_frame(tmp_path / "run.failed.rrd", L.TRACKS_2D, "Boxes2D:class_ids")) == 30
    assert not list(tmp_path.glob("*.partial.*"))


def test_an_unwritable_results_file_stops_before_touching_the_recording(no_depth_sequence, tmp_path):
    out = tmp_path / "run.rrd"
    assert runner.invoke(app, ["run", str(no_depth_sequence), "-o", str(out), "-t", "sort2d", "--depth", "none"]).exit_code == 0
    before = out.read_bytes()
    (tmp_path / "a-file").write_text("not a folder")
    r = runner.invoke(app, ["run", str(no_depth_sequence), "-o", str(out), "-t", "sort2d", "--results", str(tmp_path / "a-file" / "x.txt")])
    assert r.exit_code == 2 and "a-file/x.txt: cannot write here" in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert out.read_bytes() == before
    assert not list(tmp_path.glob("*.partial.*")) and not list(tmp_path.glob("*.failed.*"))


def test_a_failed_run_keeps_its_results_under_their_own_name(no_depth_sequence, tmp_path):
    res = tmp_path / "res.txt"
    res.write_text("1,1,1,1,1,1,1,-1,-1,-1\n")
    r = runner.invoke(app, ["run", str(no_depth_sequence), "-o", str(tmp_path / "r.rrd"), "-t", "sort2d", "--depth", "gt", "--results", str(res)])
    assert r.exit_code == 2 and "res.failed.txt" in r.output
    assert res.read_text() == "1,1,1,1,1,1,1,-1,-1,-1\n"
    rows = (tmp_path / "res.failed.txt").read_text().splitlines()
    assert rows and all(len(row.split(",")) == 10 for row in rows)  # whole rows only
    assert max(int(row.split(",")[0]) for row in rows) <= 30


def test_default_names_tell_runs_apart_and_the_same_run_replaces_its_own(no_depth_sequence, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    base = ["--no-images", "--no-depth", "-t", "sort2d"]
    names = []
    for args in (["synthetic:crossing"], [str(no_depth_sequence), "--depth", "none"], ["synthetic:crossing", "--seed", "1"],
                 ["synthetic:crossing", "--depth", "none"], ["synthetic:crossing", "--set", "max_age=5"]):
        r = runner.invoke(app, ["run", *args, *base])
        assert r.exit_code == 0, r.output
        assert "replaced" not in r.output
        names.append(r.output.split("recording: ")[1].split(" ")[0])
    assert names == [
        "recordings/synthetic-crossing-sort2d.rrd", "recordings/crossing-export-sort2d-depth_none.rrd",
        "recordings/synthetic-crossing-seed1-sort2d.rrd", "recordings/synthetic-crossing-sort2d-depth_none.rrd",
        "recordings/synthetic-crossing-sort2d-max_age5.rrd",
    ]
    r = runner.invoke(app, ["run", "synthetic:crossing", *base])
    assert r.exit_code == 0 and "(replaced the earlier one)" in r.output
    assert sorted(p.name for p in (tmp_path / "recordings").iterdir()) == sorted(n.split("/")[1] for n in names)


def test_the_detector_is_part_of_the_default_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--detector", "nanodet", "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "recordings" / "synthetic-crossing-sort2d-det_nanodet.rrd").is_file()


def test_scoring_leaves_no_folder_of_its_own_behind(no_depth_sequence, tmp_path, monkeypatch):
    """A run scored against a sequence's ``gt/`` keeps its scoring rows in a temporary folder only when the user
    asked for no results file, and removes it; with ``--results`` it makes none at all."""
    import tempfile

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    made: list[str] = []
    real = tempfile.mkdtemp
    monkeypatch.setattr(tempfile, "mkdtemp", lambda *a, **k: made.append(k.get("prefix", "")) or real(*a, **k))
    args = ["run", str(no_depth_sequence), "-t", "sort2d", "--depth", "none", "--no-images"]
    r = runner.invoke(app, [*args, "-o", str(tmp_path / "a.rrd"), "--results", str(tmp_path / "a.txt")])
    assert r.exit_code == 0 and "HOTA" in r.output, r.output
    assert "sort3d-score-" not in made
    r = runner.invoke(app, [*args, "-o", str(tmp_path / "b.rrd")])
    assert r.exit_code == 0 and "HOTA" in r.output, r.output
    assert "sort3d-score-" in made and not list(scratch.glob("sort3d-score-*"))
