"""Track a synthetic occlusion scene with two trackers and compare their ID switches.

    python examples/track_synthetic.py [crossing|crowd|long-occlusion|panning]

Writes one recording per tracker to recordings/ and prints what each decided.
"""

import sys
from pathlib import Path

from sort3d_viz.pipeline import run_tracker
from sort3d_viz.recording import RecordingSink
from sort3d_viz.runner import plan
from sort3d_viz.sources.synthetic import SyntheticSource

scenario = sys.argv[1] if len(sys.argv) > 1 else "crossing"
for name in ("sort2d", "depth"):
    source = SyntheticSource(scenario)
    run = plan(source, name, {})  # the tracker set up as `sort3d-viz run` sets it up: frame rate, depth, camera
    out = Path("recordings") / f"example-{scenario}-{name}.rrd"
    summary = run_tracker(source, run.tracker, [RecordingSink(out, source.info, name)], run.depth)
    print(f"{name:>7}: {summary.tracks} tracks, {summary.id_switches} ID switches -> sort3d-viz view {out}")
