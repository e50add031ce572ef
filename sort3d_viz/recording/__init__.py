"""Rerun recording of a tracking run: one ``.rrd`` per run, streamed to disk frame by frame.

Everything the tracker decided is logged from its ``StepRecord`` alone: detections, predictions
with their covariances, the cost matrices with the chosen assignment, births and deaths.

One module per concern: ``file`` (the ``.rrd`` and its blueprint), ``sink`` (one lane's drawing),
``layout`` (entity paths, blueprints), ``columns`` (batched logging), ``cost_table``, ``geometry``
(boxes and ellipsoids in 3D), ``markers`` (event markers, the Why text), ``trails``, ``palette``,
``depth_image``, ``readback`` (reading a recording back).
"""

from .depth_image import depth_millimetres
from .file import RecordingFile, RecordingOptions
from .markers import label_positions, why_markdown
from .palette import track_colour
from .sink import EVENT_FIELDS, RecordingSink

__all__ = [
    "EVENT_FIELDS", "RecordingFile", "RecordingOptions", "RecordingSink", "depth_millimetres",
    "label_positions", "track_colour", "why_markdown",
]
