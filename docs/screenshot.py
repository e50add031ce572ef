"""Screenshot of a recording in the real Rerun viewer, headless, at a chosen frame.

    python docs/screenshot.py RECORDING.rrd FRAME OUT.png [--inspect TRACK]

``--inspect TRACK`` opens the track inspector's tab on that track alone, with the tabs given most of their
column (what a user does by clicking the tab and the track's entity). Needs a Vulkan driver; on Debian the
software one: apt-get install mesa-vulkan-drivers.
"""

import argparse
import time
from pathlib import Path

import rerun as rr


def inspect_track(blueprint: dict, track: int) -> dict:
    """The viewer's blueprint (as ``get_blueprint`` reads it) with the track inspector's tab shown, on ``track``."""
    views = {path: parts["ViewBlueprint"] for path, parts in blueprint.items() if "ViewBlueprint" in parts}
    inspector = next(path for path, v in views.items() if str(v.get("display_name", "")).endswith(("Track inspector", "track inspector")))
    blueprint[f"{inspector}/ViewContents"] = {"ViewContents": {"query": [f"$origin/{track}"]}}
    for path, parts in blueprint.items():
        box = parts.get("ContainerBlueprint", {})
        if inspector in box.get("contents", []):
            box["active_tab"] = inspector
            tabs = path
    column = None
    for path, parts in blueprint.items():  # the column holding the tabs gives them most of its height
        box = parts.get("ContainerBlueprint", {})
        if tabs in box.get("contents", []) and box.get("row_shares"):
            shares = [1.0] * len(box["contents"])
            shares[box["contents"].index(tabs)] = 4.0
            box["row_shares"], column = shares, path
    for parts in blueprint.values():  # ... and that column is widened
        box = parts.get("ContainerBlueprint", {})
        if column in box.get("contents", []) and box.get("col_shares"):
            box["col_shares"] = [3.0 if c == column else 2.0 for c in box["contents"]]
    return blueprint


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("recording", type=Path)
parser.add_argument("frame", type=int)
parser.add_argument("out", type=Path)
parser.add_argument("--inspect", type=int, metavar="TRACK", help="show the track inspector on this track")
args = parser.parse_args()
viewer = rr.experimental.ViewerClient.spawn(headless=True, port=9877, hide_welcome_screen=True)
try:
    viewer.open(str(args.recording.resolve()))
    viewer.set_time("frame", sequence=args.frame, play_state="paused")
    if args.inspect is not None:
        time.sleep(2)
        viewer.set_blueprint(inspect_track(viewer.get_blueprint().blueprint, args.inspect), of="recording")
    time.sleep(3)  # let the views fetch and paint the frame
    viewer.save_screenshot(str(args.out.resolve()))
    print(f"{args.out}: frame {args.frame} of {args.recording.name}")
finally:
    viewer.quit()
