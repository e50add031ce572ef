"""``sort3d-viz view --web`` in a real headless Chromium: the printed link shows the recording's views.

Needs Debian's chromium and tesseract-ocr (``.ci/run`` installs them); skipped without them.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from sort3d_viz.cli import app

from .browser import Browser, chromium


def _text(png) -> str:
    return subprocess.run(["tesseract", str(png), "stdout"], capture_output=True, text=True).stdout


def _shows_first_frame(text: str) -> bool:
    """The OCR'd page shows the cost-matrix and camera views, and the table is frame 1's (OCR case varies)."""
    low = text.lower()
    return "cost matrix" in low and "camera" in low and re.search(r"Frame 1\b", text) is not None


def _serve(recording):
    proc = subprocess.Popen([sys.executable, "-m", "sort3d_viz.cli", "view", str(recording), "--web"], stdout=subprocess.PIPE, text=True)
    link = proc.stdout.readline().strip()
    assert link.startswith("open http://127.0.0.1:"), link
    return proc, link.split(" ", 1)[1]


@pytest.fixture
def browser():
    if chromium() is None or shutil.which("tesseract") is None:
        pytest.skip("needs chromium and tesseract-ocr (apt-get install chromium tesseract-ocr)")
    pytest.importorskip("websocket", reason="needs websocket-client")
    b = Browser()
    yield b
    b.close()


def test_the_printed_link_opens_the_recording_on_the_frame_timeline_at_its_first_frame(browser, tmp_path):
    out = tmp_path / "web.rrd"
    assert CliRunner().invoke(app, ["run", "-t", "sort2d", "-o", str(out), "--no-images"]).exit_code == 0
    first, link = _serve(out)
    second, link2 = _serve(out)  # a second viewer at once gets its own ports
    try:
        assert re.findall(r":(\d+)", link) != re.findall(r":(\d+)", link2)
        assert second.poll() is None
        browser.open(link + "&renderer=webgl")
        text = ""
        deadline = time.monotonic() + 150  # the wasm viewer takes a while under software GL: over 60 s on a loaded machine
        for k in range(100):
            if time.monotonic() > deadline:
                break
            time.sleep(3)
            text = _text(browser.screenshot(tmp_path / f"web{k}.png"))
            if _shows_first_frame(text):
                break
        # the recording's own views (not the welcome page), with the cost table of frame 1: the cursor is at frame 1
        assert _shows_first_frame(text), text
    finally:
        for p in (first, second):
            p.terminate()
            p.wait(10)
    time.sleep(1)
    left = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.split()
    assert left == []  # stopping view stops the viewer servers it started
