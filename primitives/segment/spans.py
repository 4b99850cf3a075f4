"""Spans of a motion: what the trainer is asked to learn from, and the points it derives.

:class:`TrainingRange` is what a user (or a labels CSV) gives: a stretch of a motion, possibly
the whole of it, with its label when known. :class:`Segment` is what segmentation derives from
those ranges: one training point's frames (a labelled segment, a window, or a cut at velocity
minima).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Segment", "TrainingRange"]


@dataclass(frozen=True)
class TrainingRange:
    """A stretch of a training motion, with its label when known.

    ``start``/``stop`` are 0-based half-open frames; ``None`` means the whole motion. ``group``
    (actor, subject, session) tells which motions are of one performer: new motion of a known
    action is calibrated like another group. ``None``: the motion is its own group.
    """

    motion: int
    start: int | None = None
    stop: int | None = None
    label: str | None = None
    group: str | None = None


@dataclass(frozen=True)
class Segment:
    """A stretch of one motion.

    Attributes
    ----------
    motion : int
        Index of the motion in the training set.
    start, stop : int
        0-based half-open frame range.
    label : str or None
        Ground truth, when known (used only to name units and to evaluate).
    """

    motion: int
    start: int
    stop: int
    label: str | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.start < self.stop:
            raise ValueError(f"segment range [{self.start}, {self.stop}) is empty or negative")

    @property
    def length(self) -> int:
        """Frames."""
        return self.stop - self.start
