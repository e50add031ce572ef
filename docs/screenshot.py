"""Screenshot of a recording in the real Rerun viewer, headless, at a chosen frame.

    python docs/screenshot.py RECORDING.rrd FRAME OUT.png

Needs a Vulkan driver; on Debian the software one: apt-get install mesa-vulkan-drivers.
"""

import sys
import time
from pathlib import Path

import rerun as rr

recording, frame, out = Path(sys.argv[1]).resolve(), int(sys.argv[2]), Path(sys.argv[3]).resolve()
viewer = rr.experimental.ViewerClient.spawn(headless=True, port=9877, hide_welcome_screen=True)
try:
    viewer.open(str(recording))
    viewer.set_time("frame", sequence=frame, play_state="paused")
    time.sleep(3)  # let the views fetch and paint the frame
    viewer.save_screenshot(str(out))
    print(f"{out}: frame {frame} of {recording.name}")
finally:
    viewer.quit()
