"""Shared test fixtures: where ../shared lives, and skipping cleanly without it; synthetic scenes written out once;
a headless Rerun viewer."""

from __future__ import annotations

import glob
import shutil
import signal
import socket
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the benchmarks/ reference implementations
SHARED = ROOT.parent / "shared"


def shared_path(*parts: str) -> Path:
    """A path under ../shared, or skip the test with the reason when it is absent (tests use the ``shared`` fixture)."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} not present (the shared data folder is only on development and CI machines)")
    return p


@pytest.fixture
def shared() -> Callable[..., Path]:
    """``shared("data", "MOT15", ...)``: a path under ../shared, or the test is skipped with the reason."""
    return shared_path


@pytest.fixture
def shared_if_present() -> Callable[..., Path | None]:
    """``shared_if_present("data", ...)``: the path under ../shared, or None (for tests that also run without it)."""
    return lambda *parts: p if (p := SHARED.joinpath(*parts)).exists() else None


@pytest.fixture(scope="session")
def scene_folder(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``scene_folder("crossing", dest, seed=0)``: a synthetic scene written as a MOTChallenge folder at ``dest``.

    Each scene is rendered and written once a test session and copied after (the panning scene takes seconds
    to render and encode; a copy, tens of milliseconds). Tests may change their copy freely.
    """
    from sort3d_viz.sources.frames import SequenceInfo
    from sort3d_viz.sources.motchallenge import write_seqinfo, write_sequence
    from sort3d_viz.sources.synthetic import SyntheticSource

    written: dict[tuple[str, int], tuple[Path, SequenceInfo]] = {}

    def make(scene: str, dest: Path, seed: int = 0) -> Path:
        if (scene, seed) not in written:
            folder = tmp_path_factory.mktemp("written") / scene
            written[scene, seed] = folder, write_sequence(SyntheticSource(scene, seed=seed), folder)
        folder, info = written[scene, seed]
        shutil.copytree(folder, dest)
        write_seqinfo(dest, info)  # named after its own folder, as write_sequence names it
        return dest

    return make


def ctrl_c_reaches() -> None:
    """``preexec_fn`` of a command a test will Ctrl-C: SIGINT at its default, as a terminal's foreground command
    has it. Started from a shell's ``&``, the tests inherit it ignored, and so would every command they start."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class HeadlessViewer:
    """A running headless Rerun viewer: its control client and the URL a recording streams to."""

    client: Any
    url: str


@pytest.fixture
def headless_viewer() -> Iterator[HeadlessViewer]:
    """A headless Rerun viewer, or a skip where none can draw. It needs a Vulkan driver (Debian's
    mesa-vulkan-drivers, which .ci/run installs): with OpenGL alone it starts, then panics at its first frame."""
    import rerun as rr

    if not glob.glob("/usr/share/vulkan/icd.d/*.json") and not glob.glob("/etc/vulkan/icd.d/*.json"):
        pytest.skip("no Vulkan driver on this machine (apt-get install mesa-vulkan-drivers)")
    port = free_port()
    try:
        client = rr.experimental.ViewerClient.spawn(headless=True, port=port, hide_welcome_screen=True)
    except Exception as exc:  # no display stack, no GPU adapter: nothing to test here
        pytest.skip(f"the headless viewer could not start: {exc}")
    yield HeadlessViewer(client, f"rerun+http://127.0.0.1:{port}/proxy")
    client.quit()
