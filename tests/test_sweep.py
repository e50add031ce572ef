"""Sweeps: a grid file expands to tracker settings; local processes and a Dask cluster agree."""

import pytest

from sort3d_viz.sweep import Grid, SweepError, load_grid, run_sweep

from .conftest import ctrl_c_reaches


def _grid(tmp_path, text):
    path = tmp_path / "grid.toml"
    path.write_text(text)
    return path


def test_grid_expands_lists_into_variants(tmp_path):
    g = load_grid(_grid(tmp_path, 'sources = ["synthetic:crossing"]\n[[trackers]]\nname = "sort2d"\n'
                                  '[[trackers]]\nname = "depth"\ndepth = ["auto", "none"]\nmax_age_seconds = [1.0, 3.0]\n'))
    assert [v.label for v in g.variants] == [
        "sort2d", "depth,max_age_seconds=1.0", "depth,max_age_seconds=3.0", "depth/none,max_age_seconds=1.0", "depth/none,max_age_seconds=3.0",
    ]


@pytest.mark.parametrize("text, needle", [
    ('sources = []\n[[trackers]]\nname = "sort2d"\n', "sources"),
    ('sources = ["synthetic:crossing"]\n', "[[trackers]]"),
    ('sources = ["synthetic:crossing"]\n[[trackers]]\nname = "kalman"\n', "unknown tracker"),
    ('sources = ["synthetic:crossing"]\n[[trackers]]\nname = "sort2d"\nmax_speed = 3\n', "no setting 'max_speed'"),
    ("sources = [", "grid.toml"),
])
def test_bad_grids_are_named(tmp_path, text, needle):
    with pytest.raises(SweepError, match="grid.toml") as exc:
        load_grid(_grid(tmp_path, text))
    assert needle in str(exc.value)


def test_local_processes_and_a_dask_cluster_give_the_same_table(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the cluster path needs Dask distributed")
    grid = Grid(["synthetic:crossing"], load_grid(_grid(tmp_path, 'sources = ["x"]\n[[trackers]]\nname = "sort2d"\n'
                                                                   '[[trackers]]\nname = "depth"\nmax_age_seconds = [1.0, 3.0]\n')).variants)
    local = run_sweep(grid, tmp_path / "local", workers=1)
    pool = run_sweep(grid, tmp_path / "pool", workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = run_sweep(grid, tmp_path / "dask", cluster=cluster.scheduler_address)
    assert local.scores == pool.scores == remote.scores
    assert set(local.scores) == {"sort2d", "depth,max_age_seconds=1.0", "depth,max_age_seconds=3.0"}
    assert local.scores["depth,max_age_seconds=3.0"]["synthetic-crossing"]["IDSW"] <= local.scores["sort2d"]["synthetic-crossing"]["IDSW"]


def test_a_recorded_sweep_writes_one_readable_recording_per_run(tmp_path):
    from sort3d_viz.recording import layout as L
    from sort3d_viz.recording.readback import component_by_frame

    grid = load_grid(_grid(tmp_path, 'sources = ["synthetic:crossing"]\n[[trackers]]\nname = "sort2d"\n'
                                     '[[trackers]]\nname = "depth"\nmax_age_seconds = [1.0, 3.0]\n'))
    result = run_sweep(grid, tmp_path / "out", workers=2, record=True)
    files = sorted((tmp_path / "out" / "recordings").rglob("*.rrd"))
    assert [f.parent.name for f in files] == ["depth,max_age_seconds=1.0", "depth,max_age_seconds=3.0", "sort2d"]
    for f in files:
        tracks = component_by_frame(f, L.TRACKS_2D, "Boxes2D:class_ids")
        assert len(tracks) > 50, f
    assert set(result.scores) == {"sort2d", "depth,max_age_seconds=1.0", "depth,max_age_seconds=3.0"}


def test_sources_in_a_grid_are_relative_to_the_grid_file(tmp_path, monkeypatch, scene_folder):
    from typer.testing import CliRunner

    from sort3d_viz.cli import app

    scene_folder("crossing", tmp_path / "data" / "crossing")
    (tmp_path / "grids").mkdir()
    grid = _grid(tmp_path / "grids", 'sources = ["../data/crossing"]\n[[trackers]]\nname = "sort2d"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    r = CliRunner().invoke(app, ["sweep", str(grid), "-o", "out"])
    assert r.exit_code == 0, r.output
    assert "crossing" in (elsewhere / "out" / "sweep.md").read_text()
    assert "[[trackers]]" in CliRunner().invoke(app, ["sweep", "--help"]).output  # TOML, not eaten as markup


def _crossing_without_depth_maps(tmp_path, scene_folder):
    import shutil

    seq = tmp_path / "data" / "crossing"
    scene_folder("crossing", seq)
    shutil.rmtree(seq / "depth")  # so a setting asking for sensor depth fails on its first frame
    shutil.rmtree(seq / "img1")
    return seq


def test_a_job_that_fails_for_its_own_reasons_is_reported_not_dropped(tmp_path, scene_folder):
    from typer.testing import CliRunner

    from sort3d_viz.cli import app

    seq = _crossing_without_depth_maps(tmp_path, scene_folder)
    grid = _grid(tmp_path, f'sources = ["{seq}"]\n[[trackers]]\nname = "sort2d"\n[[trackers]]\nname = "depth"\ndepth = ["auto", "sensor"]\n')
    result = run_sweep(load_grid(grid), tmp_path / "out", workers=2)
    assert set(result.failed) == {"depth/sensor"} and "no depth map" in result.failed["depth/sensor"]["crossing"]
    assert set(result.scores) == {"sort2d", "depth"}  # the others are scored as usual
    r = CliRunner().invoke(app, ["sweep", str(grid), "-o", str(tmp_path / "cli")])
    assert r.exit_code == 1
    table = (tmp_path / "cli" / "sweep.md").read_text()
    assert "**failed**" in table and "depth/sensor on crossing: DepthError" in table


def test_a_worker_killed_mid_sweep_has_its_jobs_run_elsewhere_and_the_table_is_complete(tmp_path, scene_folder):
    import os
    import signal
    import threading
    import time

    distributed = pytest.importorskip("distributed", reason="the cluster path needs Dask distributed")
    seq = _crossing_without_depth_maps(tmp_path, scene_folder)
    grid = load_grid(_grid(tmp_path, f'sources = ["{seq}"]\n[[trackers]]\nname = "sort2d"\n[[trackers]]\nname = "depth"\n'
                                      'max_age_seconds = [1.0, 1.5, 2.0, 3.0]\n'))
    clean = run_sweep(grid, tmp_path / "clean", workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            outcome: dict = {}
            sweep = threading.Thread(target=lambda: outcome.update(result=run_sweep(grid, tmp_path / "dask", cluster=cluster.scheduler_address)))
            sweep.start()
            deadline = time.monotonic() + 60
            while not any(client.processing().values()) and time.monotonic() < deadline:
                time.sleep(0.05)
            busy = next(addr for addr, tasks in client.processing().items() if tasks)
            pid = client.run(os.getpid, workers=[busy])[busy]
            os.kill(pid, signal.SIGKILL)  # the worker dies with a job in hand
            sweep.join(timeout=240)
    assert not sweep.is_alive()
    result = outcome["result"]
    assert not result.failed
    assert result.scores == clean.scores  # every job ran (the lost ones elsewhere), with the same outcome


def test_a_local_worker_killed_mid_sweep_loses_no_run(tmp_path, scene_folder):
    import multiprocessing
    import os
    import signal
    import threading
    import time

    seq = _crossing_without_depth_maps(tmp_path, scene_folder)
    ages = ", ".join(str(1.0 + 0.25 * k) for k in range(8))  # 8 runs of about 0.3 s each
    grid = load_grid(_grid(tmp_path, f'sources = ["{seq}"]\n[[trackers]]\nname = "depth"\nmax_age_seconds = [{ages}]\n'))
    clean = run_sweep(grid, tmp_path / "clean", workers=1)
    before = {p.pid for p in multiprocessing.active_children()}
    outcome: dict = {}
    sweep = threading.Thread(target=lambda: outcome.update(result=run_sweep(grid, tmp_path / "pool", workers=2)))
    sweep.start()
    deadline = time.monotonic() + 60
    # a results file (staged or renamed into place) means a worker has a run in hand; a fixed wait lost the race
    # on an idle machine, the four runs it had done before the kill
    while not list((tmp_path / "pool").glob("results/*/*.txt")) and time.monotonic() < deadline:
        time.sleep(0.01)
    workers = [p for p in multiprocessing.active_children() if p.pid not in before]
    os.kill(workers[0].pid, signal.SIGKILL)
    sweep.join(timeout=240)
    assert not sweep.is_alive()
    result = outcome["result"]
    assert not result.failed
    assert result.scores == clean.scores  # the lost jobs ran again, with the same outcome


def test_a_cluster_that_loses_every_worker_reports_the_runs_it_could_not_do(tmp_path, monkeypatch, scene_folder):
    import threading
    import time

    import sort3d_viz.sweep as sweep_module

    distributed = pytest.importorskip("distributed", reason="the cluster path needs Dask distributed")
    monkeypatch.setattr(sweep_module, "NO_WORKERS_S", 3.0)
    seq = _crossing_without_depth_maps(tmp_path, scene_folder)
    grid = load_grid(_grid(tmp_path, f'sources = ["{seq}"]\n[[trackers]]\nname = "depth"\nmax_age_seconds = [1.0, 1.5, 2.0, 3.0, 4.0, 5.0]\n'))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1") as cluster:
        with distributed.Client(cluster) as client:
            outcome: dict = {}
            sweep = threading.Thread(target=lambda: outcome.update(result=run_sweep(grid, tmp_path / "dask", cluster=cluster.scheduler_address)))
            sweep.start()
            deadline = time.monotonic() + 60
            while not any(client.processing().values()) and time.monotonic() < deadline:
                time.sleep(0.05)
            cluster.scale(0)  # every worker goes
            sweep.join(timeout=120)
    assert not sweep.is_alive()  # it used to wait for ever
    result = outcome["result"]
    lost = [e for per in result.failed.values() for e in per.values()]
    assert lost and all("no worker left" in e for e in lost)


def test_ctrl_c_on_a_sweep_keeps_the_table_of_the_runs_that_finished(tmp_path, scene_folder):
    """SIGINT mid-sweep: exit 130, one line saying how far it got, sweep.interrupted.md / .csv holding the runs
    that finished (they came back one by one, not all at the end), and the earlier sweep.md untouched."""
    import csv
    import signal
    import subprocess
    import sys
    import time

    seq = _crossing_without_depth_maps(tmp_path, scene_folder)
    runs = 24  # enough that two workers are still at it when the test has read two
    values = ", ".join(str(k) for k in range(1, runs + 1))
    grid = _grid(tmp_path, f'sources = ["{seq}"]\n[[trackers]]\nname = "sort2d"\nmax_age = [{values}]\n')
    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.md").write_text("an earlier sweep's table\n")  # an interrupted sweep leaves it as it was
    run = subprocess.Popen([sys.executable, "-m", "sort3d_viz", "sweep", str(grid), "--workers", "2", "-o", str(out)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, preexec_fn=ctrl_c_reaches)
    seen = ""
    deadline = time.monotonic() + 120
    while f"[2/{runs}" not in seen and run.poll() is None and time.monotonic() < deadline:  # two runs are in
        seen += run.stderr.readline()
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 130, seen + err
    assert "interrupted after" in err and f"of {runs} runs; the tables hold those" in err, err
    rows = [r for r in csv.DictReader(open(out / "sweep.interrupted.csv")) if not r["sequence"].endswith("combined")]
    assert 2 <= len(rows) < runs and all(r["HOTA"] not in ("", "failed") for r in rows), rows
    assert (out / "sweep.interrupted.md").read_text().strip()
    assert (out / "sweep.md").read_text() == "an earlier sweep's table\n"
