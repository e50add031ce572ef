"""Headless Chromium driven over the DevTools protocol: open a page, wait, take screenshots."""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

from sort3d_viz.viewer import free_port


def chromium() -> str | None:
    """The Chromium binary (Debian's ``chromium``), or None."""
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


class Browser:
    """One headless Chromium with a single page, software GL (SwiftShader) so it runs without a GPU."""

    def __init__(self, width: int = 1400, height: int = 900) -> None:
        import websocket  # websocket-client, a test dependency

        port = free_port()
        self.profile = tempfile.mkdtemp(prefix="chromium-")  # its own profile, removed when it closes
        self.proc = subprocess.Popen(
            [chromium(), "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             f"--remote-debugging-port={port}", f"--window-size={width},{height}", f"--user-data-dir={self.profile}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,  # its helpers in one group
        )
        self.ws = None
        deadline = time.time() + 30
        while True:
            try:
                tabs = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=2))
                page = next(t for t in tabs if t["type"] == "page")
                break
            except Exception:
                if time.time() > deadline:
                    self.close()
                    raise RuntimeError("chromium did not open its DevTools port")
                time.sleep(0.2)
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], suppress_origin=True, timeout=60)
        self._id = 0

    def call(self, method: str, **params) -> dict:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self._id:
                return msg.get("result", {})

    def open(self, url: str) -> None:
        self.call("Page.navigate", url=url)

    def screenshot(self, path: Path) -> Path:
        path.write_bytes(base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"]))
        return path

    def close(self) -> None:
        """Ask Chromium to quit, then end its whole process group: its helper processes write to the profile
        after the main one is killed, and the profile can only be removed once they are gone."""
        if self.ws is not None:
            try:
                self.ws.send(json.dumps({"id": self._id + 1, "method": "Browser.close"}))
                self.proc.wait(timeout=10)
            except Exception:
                pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()
        for _ in range(50):  # a helper that outlived the group signal may still be writing for a moment
            shutil.rmtree(self.profile, ignore_errors=True)
            if not os.path.exists(self.profile):
                return
            time.sleep(0.1)
