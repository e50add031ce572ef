"""Output files that never destroy an earlier one: written under a name of their own beside the
target and renamed over it only once complete; a run that fails keeps what it wrote, named so."""

from __future__ import annotations

import os
from pathlib import Path

#: How a run ended, as the sinks are told when they close.
OUTCOMES = ("done", "failed", "interrupted")


class OutputError(OSError):
    """An output that cannot be written where asked (the message names the path)."""


class StagedFile:
    """A file written at ``<stem>.partial<ext>`` beside ``target``.

    ``finish("done")`` renames it over the target; ``finish("failed")`` or ``finish("interrupted")``
    renames it to ``<stem>.failed<ext>`` / ``<stem>.interrupted<ext>`` and leaves the target alone.
    """

    def __init__(self, target: Path) -> None:
        self.target = Path(target)
        self.temp = self.target.with_name(f"{self.target.stem}.partial{self.target.suffix}")
        self.final: Path | None = None  #: where the file ended up, once finished
        self.replaced = False  #: whether finishing replaced an earlier file at the target
        if self.target.is_dir():
            raise OutputError(f"{self.target}: is a folder, not a file to write")
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            with open(self.temp, "wb"):
                pass
        except OSError as exc:
            raise OutputError(f"{self.target}: cannot write here ({exc.strerror or exc})") from None

    def kept_as(self, outcome: str) -> Path:
        """Where the file goes when the run ends with ``outcome``."""
        if outcome == "done":
            return self.target
        return self.target.with_name(f"{self.target.stem}.{outcome}{self.target.suffix}")

    def finish(self, outcome: str = "done") -> Path:
        """Move the written file to its final name (see the class docstring); idempotent."""
        if self.final is not None:
            return self.final
        if outcome not in OUTCOMES:
            raise ValueError(f"unknown outcome {outcome!r}")
        dest = self.kept_as(outcome)
        self.replaced = dest.exists()
        os.replace(self.temp, dest)
        self.final = dest
        return dest
