"""``python -m sort3d_viz``: the same command as ``sort3d-viz``."""

from .entry import main

main()
