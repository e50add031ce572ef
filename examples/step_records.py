"""Use the tracker on your own detections and read what it decided, frame by frame.

Each ``step`` takes descriptors ``[x_min, y_min, z_min, x_max, y_max, z_max, conf]`` (pixels and
metres) and returns a plain record: predictions, cost matrices, matches, births and deaths. Pass the
camera as a ``View`` and positions are in real metres; without one a nominal camera is assumed.
"""

import numpy as np

from tracker import make_tracker
from tracker.view import CameraPose, View

camera = View(camera=CameraPose(np.array([[700.0, 0, 384], [0, 700.0, 288], [0, 0, 1]])))
tracker = make_tracker("depth", frame_rate=10.0, max_age_seconds=1.5)
for frame in range(1, 8):
    near = [100 + 4 * frame, 120, 5.9, 140 + 4 * frame, 220, 6.1, 0.9]
    far = [300 - 3 * frame, 140, 11.8, 330 - 3 * frame, 210, 12.2, 0.8]
    record = tracker.step(np.array([near, far]), frame=frame, view=camera)
    stage = record.stages[0]
    print(f"frame {frame}: reported {record.output_ids.tolist()}, births {record.births.tolist()}, "
          f"matches {list(zip(record.matched_track_ids.tolist(), record.matched_det_indices.tolist()))}")
    if len(stage.track_ids):
        print(f"    {stage.name} cost ({stage.cost_label}):\n{np.round(stage.cost, 2)}")
