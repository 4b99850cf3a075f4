"""Turning a stream of window decisions into the reported action: causal decoders.

Each decoder takes the newest window decision and returns the decision to report.

- :class:`MajorityDecoder`: the majority label of the last ``n`` decisions (the default).
- :class:`HysteresisDecoder`: the reported action changes only when another label (``unknown``
  included) has been decided ``min_decisions`` times in a row. So a reported action lasts at
  least ``min_decisions`` decisions, a single stray window never shows, and the change comes
  ``min_decisions - 1`` decisions after the motion changed (the decoder's lag, bounded).
- :class:`DurationDecoder`: the same with a count per unit, learned from training: a change
  to a unit needs a share of that unit's median training duration of decisions in a row (a
  long exercise must persist longer before it is reported than a short gesture), a change
  to ``unknown`` its own count. Its lag is bounded by the largest count.

Every decoder also says where the reported action began: :attr:`Decoder.onset`, the decisions
before the newest at which the evidence for it started (for the streak decoders the streak's
first decision; for the majority filter the first of its decisions among the recent ones). A
live service reports a change up to the decoder's lag after the motion changed, and puts the
action's start at that onset.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Sequence
from typing import Protocol

from primitives.recognize.decision import Decision

__all__ = ["Decoder", "DurationDecoder", "HysteresisDecoder", "MajorityDecoder", "decisions_to_change"]


class Decoder(Protocol):
    """What the online recognizer asks of a decoder."""

    @property
    def max_lag_decisions(self) -> int: ...

    @property
    def onset(self) -> int:
        """Decisions before the newest at which the reported action began (0: at the newest)."""
        ...

    def push(self, newest: Decision) -> Decision: ...

    def reset(self) -> None: ...


def _held(label_of: Decision, newest: Decision, confidence: float) -> Decision:
    """``label_of``'s label and unit, with the newest window's distance and embedding (not computed yet)."""
    return Decision(label_of.label, label_of.unit, confidence, newest.distance, newest.source)


class MajorityDecoder:
    """The majority label of the last ``n`` decisions (confidence times its share)."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self._recent: deque[Decision] = deque(maxlen=n)
        self.reset()

    @property
    def max_lag_decisions(self) -> int:
        """Decisions after a clean change of motion until the majority reports it."""
        return (self._recent.maxlen or 1) // 2

    @property
    def onset(self) -> int:
        """Decisions before the newest at which the reported action began."""
        return self._onset

    def reset(self) -> None:
        """Forget the decisions so far."""
        self._recent.clear()
        self._reported: str | None = None
        self._onset = 0

    def push(self, newest: Decision) -> Decision:
        """Add the newest decision; the decision to report."""
        self._recent.append(newest)
        label, count = Counter(d.label for d in self._recent).most_common(1)[0]
        share = count / len(self._recent)
        if label != self._reported:
            # The change began at the first of the new label's decisions still in view.
            first = next(i for i, d in enumerate(self._recent) if d.label == label)
            self._reported, self._onset = label, len(self._recent) - 1 - first
        else:
            self._onset += 1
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

    @property
    def max_lag_decisions(self) -> int:
        """The most decisions a change is reported after the motion changed."""
        return self.min_decisions - 1

    def needed(self, decision: Decision) -> int:
        """Decisions in a row a change to ``decision``'s label needs."""
        return self.min_decisions

    @property
    def onset(self) -> int:
        """Decisions before the newest at which the reported action began (its streak's first)."""
        return self._onset

    def reset(self) -> None:
        """Forget the decisions so far."""
        self._current: Decision | None = None
        self._candidate: Decision | None = None
        self._streak = 0
        self._onset = 0

    def push(self, newest: Decision) -> Decision:
        """Add the newest decision; the decision to report."""
        if self._current is None or newest.label == self._current.label:
            self._onset = 0 if self._current is None else self._onset + 1
            self._current, self._candidate, self._streak = newest, None, 0
            return newest
        self._onset += 1
        if self._candidate is not None and newest.label == self._candidate.label:
            self._streak += 1
        else:
            self._candidate, self._streak = newest, 1
        needed = self.needed(newest)
        if self._streak >= needed:
            self._onset = self._streak - 1
            self._current, self._candidate, self._streak = newest, None, 0
            return newest
        return _held(self._current, newest, self._current.confidence * (1 - self._streak / needed))


def decisions_to_change(
    median_frames: Sequence[float | None], share: float, every: int, fallback: int, most: int = 100
) -> list[int]:
    """Per unit, the decisions in a row a change to it needs: ``share`` of its median duration.

    ``median_frames``: each unit's median training duration in frames (``None``: ``fallback``);
    ``every``: frames between decisions; ``most``: the cap (a unit of long repeated exercise
    would otherwise be reported seconds late). At least 1.
    """
    if not 0 < share <= 1:
        raise ValueError(f"share must be in (0, 1], got {share}")
    if every < 1 or most < 1:
        raise ValueError(f"every and most must be >= 1, got {every} and {most}")
    return [
        min(most, fallback if frames is None else max(1, math.floor(share * frames / every)))
        for frames in median_frames
    ]


class DurationDecoder(HysteresisDecoder):
    """The reported action changes after a count of decisions in a row that depends on the new label.

    The hysteresis decoder with a count per unit; its lag is that of the largest count.

    Parameters
    ----------
    per_unit : sequence of int
        Decisions in a row a change to unit ``u`` needs (:func:`decisions_to_change`).
    to_unknown : int
        Decisions in a row a change to ``unknown`` needs.
    """

    def __init__(self, per_unit: Sequence[int], to_unknown: int) -> None:
        if any(m < 1 for m in per_unit) or to_unknown < 1:
            raise ValueError(f"counts must be >= 1, got {list(per_unit)} and {to_unknown}")
        self.per_unit = list(per_unit)
        self.to_unknown = to_unknown
        super().__init__(max([*self.per_unit, to_unknown]))

    def needed(self, decision: Decision) -> int:
        """Decisions in a row a change to ``decision``'s label needs."""
        return self.to_unknown if decision.unit < 0 else self.per_unit[decision.unit]
