"""How the trainer reports its progress: a callable ``(stage, fraction)``."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["Progress", "silent"]

Progress = Callable[[str, float], None]


def silent(stage: str, fraction: float) -> None:
    """A progress report that reports nothing."""
