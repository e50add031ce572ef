"""What a run's files are called: the recording's stem from its source, lanes and choices, the results
file's from its sequence, each lane's label, and the check that no two sources land on one file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .outputs import safe_component
from .replay import is_results_lane, lane_label
from .runner import lane_names
from .sources import source_slug


def lane_labels(specs: list[str]) -> dict[str, str]:
    """The name each lane shows: a tracker's own, a results file's tracker folder or stem (made unique)."""
    out = {t: t for t in specs if not is_results_lane(t)}  # trackers keep their own names
    for t in specs:
        if is_results_lane(t):
            label = lane_label(t)
            base = label = f"{label}-results" if label in out.values() or label in lane_names() else label
            n = 2
            while label in out.values():
                label, n = f"{base}-{n}", n + 1
            out[t] = label
    return {t: out[t] for t in specs}


def run_name(src: Any, trackers: list[str], detector: str, depth: str, settings: list[str], seed: int) -> str:
    """The default file stem of a run: source, trackers, and detector, depth and settings when not the defaults.

    Runs that differ in any of them get different files; the same run again replaces its own.
    """
    parts = [source_slug(src) + (f"-seed{seed}" if src.info.name.startswith("synthetic-") and seed else ""), "+".join(trackers)]
    if detector != "auto":
        parts.append("det_" + (Path(detector).stem if detector.endswith(".onnx") else detector))
    if depth != "auto":
        parts.append("depth_" + (Path(depth.partition(":")[2]).stem if depth.startswith("model:") else depth))
    parts += [item.replace("=", "") for item in sorted(settings)]
    return safe_component("-".join(parts))


def results_stem(src: Any) -> str:
    """The results file's name for a source (before ``.txt``): its sequence name, made one safe file name."""
    return safe_component(src.info.name if src.offers.results_format == "mot" else getattr(src, "seq", src.info.name))


def output_clash(sources: list[Any], stems: list[str]) -> str | None:
    """A line naming two sources whose outputs would land on one file (names equal but for case count too:
    they are one file on a case-insensitive disk), or None."""
    seen: dict[str, Any] = {}
    for src, stem in zip(sources, stems):
        other = seen.setdefault(stem.lower(), src)
        if other is not src:
            return (f"{_where(other)} and {_where(src)} would both be written as {stem!r}: "
                    "track them in separate runs or give them different names (seqinfo.ini's name=)")
    return None


def _where(src: Any) -> str:
    return str(getattr(src, "folder", None) or getattr(src, "root", None) or src.info.name)
