"""What every benchmark prints first: the machine and the versions, so figures can be compared."""

from __future__ import annotations

import os
import platform
import sys
from importlib.metadata import version


def machine_line() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), cpu)
    except OSError:
        pass
    libs = ", ".join(f"{p} {version(p)}" for p in ("numpy", "scipy", "filterpy", "rerun-sdk"))
    return f"machine: {cpu}, {os.cpu_count()} cores; Python {sys.version.split()[0]}; {libs}"
