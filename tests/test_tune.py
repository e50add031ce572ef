"""``tune``: Optuna's TPE over a tracker's settings, resumable, reported against the defaults on held-out scenes."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.sources import open_sources
from sort3d_viz.tune import Tuner, TuneError, defaults_in, search_space

pytest.importorskip("optuna", reason="optuna is a dependency of tune")

SPACE = ["iou_threshold=0.05:0.6:0.05", "max_age=1:20", "min_hits=1:4"]


def _trial_params(out):
    import optuna

    study = optuna.load_study(study_name="sort3d-tune", storage=f"sqlite:///{out / 'study.db'}")
    return [t.params for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))]


def test_a_tune_killed_mid_trial_resumes_to_where_an_uninterrupted_one_ends(tmp_path):
    scene = open_sources("synthetic:crossing")
    space = search_space("sort2d", SPACE)
    whole = Tuner(scene, "sort2d", space, tmp_path / "whole", seed=3)
    whole.run(4)

    calls = 0

    def dies_on_the_third_trial(fn, jobs):
        nonlocal calls
        calls += 1
        if calls == 3:
            raise KeyboardInterrupt  # as Ctrl-C (or a kill) would, with the third trial asked and running
        return map(fn, jobs)

    cut = Tuner(scene, "sort2d", space, tmp_path / "cut", seed=3, map_jobs=dies_on_the_third_trial)
    with pytest.raises(KeyboardInterrupt):
        cut.run(4)
    assert cut.completed() == 2
    resumed = Tuner(scene, "sort2d", space, tmp_path / "cut", seed=3)  # the running trial is marked failed
    resumed.run(4)
    assert _trial_params(tmp_path / "cut") == _trial_params(tmp_path / "whole")  # the same settings tried, in order
    assert resumed.completed() == whole.completed() == 4 and len({tuple(p.items()) for p in _trial_params(tmp_path / "whole")}) > 1
    assert _trial_params(tmp_path / "whole")[0] == {"iou_threshold": 0.3, "max_age": 1, "min_hits": 3}  # the defaults first


def test_tune_reports_the_best_against_the_defaults_and_checks_held_out_scenes(tmp_path):
    out = tmp_path / "t"
    args = ["tune", "synthetic:crossing", "-t", "sort2d", "--trials", "3", "--check", "synthetic:crowd", "-o", str(out)]
    for p in SPACE:
        args += ["--param", p]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "best settings: `sort3d-viz run SEQ -t sort2d --set iou_threshold=" in r.output
    assert "| tuned on | synthetic (1) |" in r.output and "| checked on | synthetic (1) |" in r.output
    assert (out / "tune.md").read_text().startswith("best HOTA")
    again = CliRunner().invoke(app, args[:5] + ["4"] + args[6:])  # one more trial on the same study
    assert again.exit_code == 0 and "resuming" in again.output and "after 4 trials" in again.output
    other = CliRunner().invoke(app, ["tune", "synthetic:crowd", "-t", "sort2d", "--trials", "1", "-o", str(out)])
    assert other.exit_code == 2 and "holds a study of other settings" in other.output


def test_the_default_space_starts_from_the_defaults():
    assert defaults_in("depth", search_space("depth"))["metric_gate"] == 10.0
    assert defaults_in("sort2d", search_space("sort2d", ["max_age=5:9"])) == {}  # the default (1) is outside: not enqueued


@pytest.mark.parametrize("spec, message", [
    ("nope=1:2", "has no setting 'nope'"), ("max_age=5:1", "LOW < HIGH"), ("max_age=a:b", "NAME=LOW:HIGH"), ("max_age=1:5:0", "STEP > 0"),
])
def test_bad_params_are_one_line(spec, message):
    with pytest.raises(TuneError, match=message):
        search_space("sort2d", [spec])
    r = CliRunner().invoke(app, ["tune", "synthetic:crossing", "-t", "sort2d", "--param", spec])
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output


def test_a_check_on_a_tuned_sequence_is_refused():
    r = CliRunner().invoke(app, ["tune", "synthetic:crossing", "--check", "synthetic:crossing"])
    assert r.exit_code == 2 and "also tuned on" in r.output
