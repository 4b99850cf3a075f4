"""Turning a stream of window decisions into the reported action: causal decoders.

Each decoder takes the newest window decision and returns the decision to report.

- :class:`MajorityDecoder`: the majority label of the last ``n`` decisions (the default).
- :class:`HysteresisDecoder`: the reported action changes only when another label (``unknown``
  included) has been decided ``min_decisions`` times in a row. So a reported action lasts at
  least ``min_decisions`` decisions, a single stray window never shows, and the change comes
  ``min_decisions - 1`` decisions after the motion changed (the decoder's lag, bounded).
"""

from __future__ import annotations

from collections import Counter, deque
from typing import Protocol

from primitives.recognize.decision import Decision

__all__ = ["Decoder", "HysteresisDecoder", "MajorityDecoder"]


class Decoder(Protocol):
    """What the online recognizer asks of a decoder."""

    def push(self, newest: Decision) -> Decision: ...

    def reset(self) -> None: ...


def _held(label_of: Decision, newest: Decision, confidence: float) -> Decision:
    """``label_of``'s label and unit, with the newest window's distance and embedding."""
    return Decision(label_of.label, label_of.unit, confidence, newest.distance, newest.embedding)


class MajorityDecoder:
    """The majority label of the last ``n`` decisions (confidence times its share)."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self._recent: deque[Decision] = deque(maxlen=n)

    def reset(self) -> None:
        """Forget the decisions so far."""
        self._recent.clear()

    def push(self, newest: Decision) -> Decision:
        """Add the newest decision; the decision to report."""
        self._recent.append(newest)
        label, count = Counter(d.label for d in self._recent).most_common(1)[0]
        share = count / len(self._recent)
        if label == newest.label:
            return _held(newest, newest, newest.confidence * share)
        last = next(d for d in reversed(self._recent) if d.label == label)
        return _held(last, newest, last.confidence * share)


class HysteresisDecoder:
    """The reported action changes after ``min_decisions`` decisions in a row of another label."""

    def __init__(self, min_decisions: int) -> None:
        if min_decisions < 1:
            raise ValueError(f"min_decisions must be >= 1, got {min_decisions}")
        self.min_decisions = min_decisions
        self.reset()

    def reset(self) -> None:
        """Forget the decisions so far."""
        self._current: Decision | None = None
        self._candidate: Decision | None = None
        self._streak = 0

    def push(self, newest: Decision) -> Decision:
        """Add the newest decision; the decision to report."""
        if self._current is None or newest.label == self._current.label:
            self._current, self._candidate, self._streak = newest, None, 0
            return newest
        if self._candidate is not None and newest.label == self._candidate.label:
            self._streak += 1
        else:
            self._candidate, self._streak = newest, 1
        if self._streak >= self.min_decisions:
            self._current, self._candidate, self._streak = newest, None, 0
            return newest
        return _held(self._current, newest, self._current.confidence * (1 - self._streak / self.min_decisions))
