"""A small progress bar on standard error (silent when it is not a terminal)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Render ``(stage, fraction)`` progress reports as one updating line.

    Parameters
    ----------
    stream : file, default=sys.stderr
    enabled : bool, optional
        Default: only when ``stream`` is a terminal.
    """

    def __init__(self, stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.start = time.monotonic()
        self._last = ""

    def __call__(self, stage: str, fraction: float) -> None:
        """Report progress of ``stage`` (0..1)."""
        if not self.enabled:
            return
        width = 30
        done = round(width * max(0.0, min(1.0, fraction)))
        bar = "#" * done + "." * (width - done)
        line = f"\r{stage:<18} [{bar}] {100 * fraction:5.1f}% {time.monotonic() - self.start:6.1f}s"
        if line != self._last:
            self.stream.write(line)
            self.stream.flush()
            self._last = line

    def close(self) -> None:
        """End the line."""
        if self.enabled and self._last:
            self.stream.write("\n")
            self.stream.flush()
