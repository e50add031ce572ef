"""What each tracker setting means, read from the ``#:`` comments beside the config fields.

The comments are the one place a setting is explained; ``sort3d-viz trackers`` prints them.
"""

from __future__ import annotations

import inspect
import re

_INLINE = re.compile(r"^\s+(\w+)\s*:[^=]*=.*#:\s*(.*)$")
_FIELD = re.compile(r"^\s+(\w+)\s*:[^=]*=")
_ABOVE = re.compile(r"^\s+#:\s?(.*)$")


def field_docs(config_cls: type) -> dict[str, str]:
    """``{field: explanation}`` from ``#:`` comments on the field's line or on the lines just above it."""
    try:
        lines = inspect.getsource(config_cls).splitlines()
    except (OSError, TypeError):  # no source shipped: nothing to explain
        return {}
    docs: dict[str, str] = {}
    pending: list[str] = []
    for line in lines:
        above = _ABOVE.match(line)
        if above:
            pending.append(above.group(1).strip())
            continue
        inline = _INLINE.match(line)
        field = _FIELD.match(line)
        if field:
            text = " ".join(pending + ([inline.group(2).strip()] if inline else []))
            if text:
                docs[field.group(1)] = text
        pending = []
    return docs
