"""Ordering a performer's frames: duplicates dropped, late frames reordered within a bound, gaps found.

Frames arrive with sequence numbers. A frame whose number was already accepted is a duplicate.
A frame older than the last released is late beyond the bound and rejected. Frames ahead of
the next expected number wait in a small buffer until the missing ones arrive. When the buffer
holds more than ``reorder`` frames, the missing numbers are declared a gap and skipped; the
filter bridges them.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Released", "Reorderer"]


@dataclass(frozen=True, slots=True)
class Released:
    """A frame ready for processing, or a gap of ``missing`` frames before it."""

    seq: int
    t: float
    values: np.ndarray
    missing: int = 0


@dataclass
class Reorderer:
    """Sequence-number ordering with a bounded reorder window.

    Parameters
    ----------
    reorder : int, default=4
        Frames that may arrive early before the missing ones are given up.
    """

    reorder: int = 4
    next_seq: int | None = None
    _pending: dict[int, tuple[float, np.ndarray]] = field(default_factory=dict)
    # Recently released numbers, to tell a duplicate from a late frame (bounded memory).
    _recent: deque[int] = field(default_factory=lambda: deque(maxlen=1024))
    _recent_set: set[int] = field(default_factory=set)
    duplicates: int = 0
    late: int = 0
    gaps: int = 0
    missing: int = 0

    def push(self, seq: int, t: float, values: np.ndarray) -> tuple[str, list[Released]]:
        """Offer a frame. Returns (verdict, frames released in order).

        verdict is ``"ok"``, ``"duplicate"`` or ``"late"``.
        """
        if self.next_seq is None:
            self.next_seq = seq
        if seq == self.next_seq and not self._pending:
            # The common case, a frame in order with none waiting: released at once.
            self._remember(seq)
            self.next_seq = seq + 1
            return "ok", [Released(seq, t, values)]
        if seq < self.next_seq:
            if seq in self._pending:
                self.duplicates += 1
                return "duplicate", []
            if seq in self._recent_set:
                self.duplicates += 1
                return "duplicate", []
            self.late += 1
            return "late", []
        if seq in self._pending:
            self.duplicates += 1
            return "duplicate", []
        self._pending[seq] = (t, values)
        return "ok", self._release()

    def _remember(self, seq: int) -> None:
        if len(self._recent) == self._recent.maxlen:
            self._recent_set.discard(self._recent[0])
        self._recent.append(seq)
        self._recent_set.add(seq)

    def _release(self) -> list[Released]:
        out: list[Released] = []
        assert self.next_seq is not None
        while True:
            if self.next_seq in self._pending:
                t, v = self._pending.pop(self.next_seq)
                out.append(Released(self.next_seq, t, v))
                self._remember(self.next_seq)
                self.next_seq += 1
            elif len(self._pending) > self.reorder:
                first = min(self._pending)
                gap = first - self.next_seq
                self.gaps += 1
                self.missing += gap
                t, v = self._pending.pop(first)
                out.append(Released(first, t, v, missing=gap))
                self._remember(first)
                self.next_seq = first + 1
            else:
                return out

    def flush(self) -> list[Released]:
        """Release everything still waiting (end of stream), gaps included."""
        out: list[Released] = []
        while self._pending:
            first = min(self._pending)
            gap = first - (self.next_seq or first)
            if gap:
                self.gaps += 1
                self.missing += gap
            t, v = self._pending.pop(first)
            out.append(Released(first, t, v, missing=gap))
            self.next_seq = first + 1
        return out
