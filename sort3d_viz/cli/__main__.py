"""``python -m sort3d_viz.cli``."""

from . import app

app()
