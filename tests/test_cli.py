"""The command line through typer's runner: the default run, exports, and user mistakes."""

import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app
from sort3d_viz.sources.motchallenge import MOTSequence, read_rows
from sort3d_viz.recording.readback import component_by_frame

runner = CliRunner()


def test_run_default_writes_a_recording_and_results(tmp_path):
    out, res = tmp_path / "run.rrd", tmp_path / "res.txt"
    r = runner.invoke(app, ["run", "--out", str(out), "--results", str(res)])
    assert r.exit_code == 0, r.output
    assert "ID switches" in r.output and "sort3d-viz view" in r.output
    frames = component_by_frame(out, "world/camera/image/tracks", "Boxes2D:class_ids")
    assert max(frames) == 90
    rows = read_rows(res, 10)
    assert len(rows) > 100 and set(rows[:, 0]) <= set(range(1, 91))


def test_run_writes_to_recordings_by_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "recordings" / "synthetic-crossing-sort2d.rrd").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "synthetic:nowhere"], "unknown scenario"),
        (["run", "-t", "kalmanzilla"], "unknown tracker"),
        (["run", "--set", "min_hits=soon"], "not a valid int"),
        (["run", "--set", "nonsense=1"], "expected NAME=VALUE"),
        (["run", "--set", "max_age=soon"], "not a valid int"),  # an optional setting (default None) is typed by its annotation
        (["run", "/no/such/sequence"], "no such file"),
        (["synth", "atlantis", "x"], "unknown scenario"),
        (["view", "missing.rrd"], "no such recording"),
    ],
)
def test_user_mistakes_give_one_line_and_exit_2(args, needle):
    r = runner.invoke(app, args)
    assert r.exit_code == 2
    assert needle in r.output
    assert "Traceback" not in r.output
    assert len([line for line in r.output.splitlines() if line.startswith("error:")]) == 1


def test_an_optional_setting_takes_a_number_or_none():
    from sort3d_viz.cli.common import parse_settings

    assert parse_settings("depth", ["max_age=5"]) == {"max_age": 5}
    assert parse_settings("depth", ["max_age=none"]) == {"max_age": None}
    from tracker import make_tracker

    assert make_tracker("depth", max_age=5, frame_rate=7.0).model.lifecycle.max_age == 5  # frames, not seconds
    assert make_tracker("depth", frame_rate=7.0).model.lifecycle.max_age == round(1.5 * 7)


def test_unwritable_output_path_is_a_user_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = runner.invoke(app, ["run", "--out", str(blocker / "sub" / "x.rrd")])
    assert r.exit_code == 2 and "cannot write" in r.output


def test_synth_writes_a_sequence_that_runs_like_any_other(tmp_path):
    seq = tmp_path / "crossing"
    r = runner.invoke(app, ["synth", "crossing", str(seq)])
    assert r.exit_code == 0, r.output
    for sub in ("seqinfo.ini", "camera.json", "img1/000001.jpg", "depth/000090.png", "det/det.txt", "gt/gt.txt"):
        assert (seq / sub).exists(), sub
    src = MOTSequence(seq)
    assert src.info.length == 90 and src.info.camera is not None
    first = next(iter(src.frames()))
    assert first.depth is not None and first.depth.max() > 5 and first.truth is not None
    out = tmp_path / "seq.rrd"
    r = runner.invoke(app, ["run", str(seq), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "ID switches" in r.output


def test_trackers_explains_every_setting():
    import dataclasses

    from tracker import TRACKERS

    r = runner.invoke(app, ["trackers"])
    assert r.exit_code == 0
    text = " ".join(r.output.split())
    assert "frames per second of the sequence" in text and "metres per second squared" in text
    lines = r.output.splitlines()
    for name, spec in TRACKERS.items():
        for f in dataclasses.fields(spec.config):
            at = next(i for i, line in enumerate(lines) if line.strip().startswith(f"{f.name} = "))
            assert lines[at + 1].startswith(" " * 8), f"{name}.{f.name} has no explanation"


def test_event_causes_count_frames_in_words():
    from sort3d_viz.events import frames

    assert (frames(1), frames(3)) == ("1 frame", "3 frames")


def test_version_and_short_help():
    from sort3d_viz import __version__

    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"sort3d-viz {__version__}"
    for args in (["-h"], ["run", "-h"]):
        r = runner.invoke(app, args)
        assert r.exit_code == 0 and r.output.startswith("Usage: ") and "[OPTIONS]" in r.output  # the runner names it "root"


def test_every_command_help_has_examples_and_plain_metavars():
    """Each command's --help ends with examples of itself, and no value is shown as a Python type
    (``<list[str]>`` as an option's metavar, ``{RECORDING...}...``)."""
    import re

    from sort3d_viz.cli.common import EXAMPLES

    names = [c.name or c.callback.__name__ for c in app.registered_commands]
    assert sorted(names) == sorted(EXAMPLES)
    for name in names:
        r = runner.invoke(app, [name, "-h"])
        assert r.exit_code == 0, (name, r.output)
        examples = r.output.split("Examples:\n", 1)[1].splitlines()
        assert examples and all(e.strip().startswith(f"sort3d-viz {name}") for e in examples if e.strip()), (name, examples)
        options = r.output.split("Options:", 1)[1].split("Examples:")[0]
        assert not re.search(r"^\s+-\S*(, --\S+)? <", options, re.M), (name, options)  # e.g. "--track <int>"
        assert "...}..." not in r.output.splitlines()[0], r.output.splitlines()[0]


def test_a_negative_seed_is_refused_before_the_run_starts(tmp_path):
    r = runner.invoke(app, ["run", "--seed", "-3", "-t", "sort2d", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code == 2 and "'--seed'" in r.output and "greater than or equal to 0" in r.output
    assert not list(tmp_path.iterdir())


def test_an_unknown_benchmark_is_one_line(tmp_path):
    r = runner.invoke(app, ["eval", "--benchmark", "MOT18", str(tmp_path), str(tmp_path / "res.txt")])
    assert r.exit_code == 2 and r.output.strip().splitlines() == ["error: --benchmark 'MOT18': choose auto, MOT15, MOT16, MOT17, MOT20, KITTI"]


def test_an_empty_ground_truth_file_is_one_line_naming_it(tmp_path):
    seq = tmp_path / "seq"
    assert runner.invoke(app, ["synth", "crossing", str(seq)]).exit_code == 0
    (seq / "gt" / "gt.txt").write_text("")
    r = runner.invoke(app, ["run", str(seq), "-t", "sort2d", "--no-images", "-o", str(tmp_path / "r.rrd")])
    assert r.exit_code == 2 and r.output.strip().splitlines() == [f"error: {seq / 'gt' / 'gt.txt'}: holds no rows (a sequence without ground truth has no gt/gt.txt)"]


def test_python_dash_m_runs_the_same_command():
    import subprocess
    import sys

    from sort3d_viz import __version__

    r = subprocess.run([sys.executable, "-m", "sort3d_viz", "--version"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == f"sort3d-viz {__version__}"


def test_a_bug_keeps_its_traceback_and_a_user_mistake_does_not(tmp_path, monkeypatch):
    """Only the user's mistakes (``UserError``, the tracker's ``TrackerInputError``) print as ``error:`` with exit 2:
    a plain ValueError from inside the run is a bug and must surface as one, not as a one-line message."""
    from sort3d_viz.recording import RecordingSink

    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "--set", "iou_threshold=2",
                            "-o", str(tmp_path / "a.rrd")])
    assert r.exit_code == 2 and "error: setting iou_threshold=2" in r.output, r.output

    def broken(self, *args, **kwargs):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(RecordingSink, "on_frame", broken)  # a bug in the middle of the run
    r = runner.invoke(app, ["run", "synthetic:crossing", "-t", "sort2d", "--no-images", "-o", str(tmp_path / "b.rrd")])
    assert isinstance(r.exception, ValueError) and "operands" in str(r.exception)
    assert "error: operands" not in r.output
