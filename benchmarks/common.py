"""What every benchmark prints first: the machine and the versions, so figures can be compared; and how it pins itself."""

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


def pin_to_one_core() -> str:
    """Run on a single CPU so the figures are per core; says which."""
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}, 1 BLAS thread"
    return "not pinned (no sched_setaffinity), 1 BLAS thread"
