"""Turning a stream of window decisions into the reported action: causal decoders.

Each decoder takes the newest window decision and returns the decision to report.

- :class:`MajorityDecoder`: the majority label of the last ``n`` decisions (the default).
- :class:`HysteresisDecoder`: the reported action changes only when another label (``unknown``
  included) has been decided ``min_decisions`` times in a row. So a reported action lasts at
  least ``min_decisions`` decisions, a single stray window never shows, and the change comes
  ``min_decisions - 1`` decisions after the motion changed (the decoder's lag, bounded). Units
  of one label (``Jog``, ``Jog#2``) are one action: windows that move between them continue
  it, and count towards one streak.
- :class:`DurationDecoder`: the same with a count per unit, learned from training: a change
  to a unit needs a share of that unit's median training duration of decisions in a row (a
  long exercise must persist longer before it is reported than a short gesture), a change
  to ``unknown`` its own count. Its lag is bounded by the largest count.
- :class:`EvidenceDecoder`: an online Viterbi over the labels and ``unknown``, scored by the
  window's distance to every unit, with a cost per change of state. A change is reported
  once the evidence for the new state, summed over its decisions, outweighs the cost: a clear
  change after a decision or two, a window that is nearly as close to the current unit never.
  Its lag is bounded by ``max_decisions``.
- The segments decoder: the evidence decoder with ``lag`` > 0. It keeps the Viterbi
  backpointers of its last ``lag`` decisions, so that :meth:`EvidenceDecoder.tail` gives the
  states of those decisions on today's best path: a segment reported live that later evidence
  outweighs (a flicker, or a change reported a few decisions early or late) is revised within
  the lag, and a decision older than the lag is final (fixed-lag decoding).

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

import numpy as np

from primitives.recognize.decision import Decision
from primitives.recognize.kernels import viterbi_step
from primitives.recognize.novelty import unit_labels
from primitives.vocab.vocabulary import UNKNOWN, base_label

__all__ = [
    "Decoder",
    "DurationDecoder",
    "EvidenceDecoder",
    "HysteresisDecoder",
    "MajorityDecoder",
    "decisions_to_change",
    "state_scores",
]

#: Largest distance (over ``unknown_distance``) a decision's evidence counts: one window far
#: from everything weighs at most 2**2 - 1 = 3 against a unit, not without bound.
DISTANCE_CAP = 2.0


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
    """``label_of``'s label and unit, with the newest window's distance, novelty and embedding
    (not computed yet)."""
    return Decision(
        label_of.label, label_of.unit, confidence, newest.distance, newest.source, novelty_ratio=newest.novelty_ratio
    )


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
        label = base_label(newest.label)
        if self._current is None or label == base_label(self._current.label):
            self._onset = 0 if self._current is None else self._onset + 1
            self._candidate, self._streak = None, 0
            if self._current is not None and newest.unit != self._current.unit:
                # Another unit of the same label ("Jog#2" for "Jog"): the same action goes on.
                return _held(self._current, newest, newest.confidence)
            self._current = newest
            return newest
        self._onset += 1
        if self._candidate is not None and label == base_label(self._candidate.label):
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


def _as_novelty(unit_distances: np.ndarray, ratio: float) -> np.ndarray:
    """The distances to every unit scaled so that the nearest is ``ratio``, the window's novelty
    over its rule's threshold: ``unknown`` then wins a decision where the rule says so, and the
    units keep their proportions. Unchanged where no unit has a finite, positive distance."""
    nearest = float(unit_distances.min()) if unit_distances.size else math.inf
    if not (0.0 < nearest < math.inf) or not math.isfinite(ratio):
        return unit_distances
    return unit_distances * (ratio / nearest)


def state_scores(unit_distances: np.ndarray) -> np.ndarray:
    """One decision's evidence per state: ``-min(d_u, cap)**2`` for each unit ``u``, ``-1`` for
    ``unknown`` (last), so that the best state is the unit nearer than ``unknown_distance``, or
    ``unknown`` when none is."""
    d = np.minimum(np.asarray(unit_distances, dtype=np.float64), DISTANCE_CAP)
    return np.append(-(d**2), -1.0)


class EvidenceDecoder:
    """Online Viterbi over the labels and ``unknown`` with a cost for every change of state.

    The states are the units' labels (units ``Jog`` and ``Jog#2`` are one state) and
    ``unknown``. Each decision scores them (:func:`state_scores`; a label by its nearest
    unit). The score of the best path ending in state ``s`` is ``score(s) = e(s) +
    max(score_prev(s), max(score_prev) - switch_cost)``, and the reported state is the best
    path's last: the state of highest score (the current one on ties). So a change is reported
    when the new state's evidence, summed since the change, outweighs ``switch_cost``; its
    onset is where that path entered the state. If the window decisions name another state
    ``max_decisions`` times in a row, it is reported then at the latest: the lag is bounded.
    A label's run is reported as one unit: the window's own when it named the label, else the
    label's unit nearest the window. Under a novelty rule other than the distance's (a
    decision's :attr:`~primitives.recognize.decision.Decision.novelty_ratio`), a window's
    distances are first scaled so that the nearest is its novelty ratio: ``unknown``'s
    evidence is then the rule's, and the labels' proportions are kept.

    Parameters
    ----------
    unit_names : sequence of str
        The vocabulary's unit names, by id.
    switch_cost : float
        The cost of a change, in squared distances over ``unknown_distance``.
    max_decisions : int or None
        Window decisions in a row that force a change (``None``: none does; a decoder with a
        ``lag`` revises within it instead).
    lag : int, default=0
        Decisions whose states the best path may still revise (:meth:`tail`); 0 keeps none.
    """

    def __init__(self, unit_names: Sequence[str], switch_cost: float, max_decisions: int | None, lag: int = 0) -> None:
        if not switch_cost > 0 or not math.isfinite(switch_cost):
            raise ValueError(f"switch_cost must be a positive number, got {switch_cost}")
        if max_decisions is not None and max_decisions < 1:
            raise ValueError(f"max_decisions must be >= 1, got {max_decisions}")
        if lag < 0:
            raise ValueError(f"lag must be >= 0, got {lag}")
        self.unit_names = list(unit_names)
        self.switch_cost = float(switch_cost)
        self.max_decisions = max_decisions
        self.lag = lag
        # The states are the labels (units "Jog" and "Jog#2" are one state), then unknown.
        self._labels = list(dict.fromkeys(base_label(n) for n in self.unit_names))
        self._label_of = unit_labels([base_label(n) for n in self.unit_names])
        self.reset()

    @property
    def max_lag_decisions(self) -> int:
        """The most decisions a change is reported after the window decisions changed (without
        ``max_decisions``, after which it is final: the ``lag``)."""
        return self.max_decisions - 1 if self.max_decisions is not None else self.lag

    @property
    def onset(self) -> int:
        """Decisions before the newest at which the best path entered the reported state."""
        return self._count - 1 - int(self._entered[self._state]) if self._state >= 0 else 0

    def reset(self) -> None:
        """Forget the decisions so far."""
        n = len(self._labels) + 1
        self._scores = np.zeros(n)
        self._entered = np.zeros(n, dtype=np.int64)
        self._state = -1
        self._unit = -1
        self._count = 0
        self._streak_state = -1
        self._streak = 0
        # Per decision after the first, each state's predecessor on its best path (the newest last).
        self._back: deque[np.ndarray] = deque(maxlen=self.lag)

    @property
    def novelty(self) -> float:
        """How far the best path ending in ``unknown`` leads every label's (negative: trails it),
        in squared distances over ``unknown_distance``: evidence for unseen motion summed
        over time rather than one window's distance (``nan`` before the first decision)."""
        if self._state < 0:
            return math.nan
        return float(self._scores[-1] - self._scores[:-1].max())

    def tail(self) -> list[str]:
        """The labels of the newest decisions (at most ``lag + 1``, oldest first) on the best path
        ending in the reported state: what the reported segments are, revised by the evidence since."""
        if self._state < 0:
            return []
        state = self._state
        states = [state]
        for back in reversed(self._back):
            state = int(back[state])
            states.append(state)
        names = [*self._labels, UNKNOWN]
        return [names[s] for s in reversed(states)]

    def _state_of(self, decision: Decision) -> int:
        return int(self._label_of[decision.unit]) if decision.unit >= 0 else len(self._labels)

    def push(self, newest: Decision) -> Decision:
        """Add the newest decision (with :attr:`Decision.unit_distances`); the decision to report."""
        if newest.unit_distances is None or len(newest.unit_distances) != len(self.unit_names):
            raise ValueError(f"the evidence decoder needs the distances to all {len(self.unit_names)} units")
        mine = self._state_of(newest)
        t = self._count
        self._count += 1
        first = self._state < 0
        back = np.empty(len(self._labels) + 1, dtype=np.int64)
        distances = np.ascontiguousarray(newest.unit_distances, dtype=np.float64)
        if newest.novelty_ratio is not None:
            distances = _as_novelty(distances, newest.novelty_ratio)
        viterbi_step(
            distances, self._label_of, DISTANCE_CAP, self.switch_cost, first, t, self._scores,
            self._entered, back,
        )  # fmt: skip
        if first:
            self._state, self._unit = mine, newest.unit
            self._streak_state, self._streak = mine, 0
            return newest
        if self.lag:
            self._back.append(back)
        previous = self._state
        scores = self._scores
        if mine == self._state:
            self._streak = 0
        else:
            self._streak = self._streak + 1 if mine == self._streak_state else 1
        self._streak_state = mine
        if self.max_decisions is not None and self._streak >= self.max_decisions:
            # The bound on the lag: the window decisions have named this state long enough.
            self._state, scores[mine] = mine, 0.0
            self._entered[mine] = t - self._streak + 1
        elif scores[self._state] < 0.0:
            self._state = int(np.argmax(scores))
        if self._state == mine:
            self._streak = 0
        if self._state != previous:
            # A label's run reports one unit: the window's own, or the label's nearest to it.
            if mine == self._state:
                self._unit = newest.unit
            elif self._state == len(self._labels):
                self._unit = -1
            else:
                members = np.flatnonzero(self._label_of == self._state)
                self._unit = int(members[np.argmin(newest.unit_distances[members])])
        if newest.unit == self._unit:
            return newest
        if self._unit < 0:
            return Decision(
                UNKNOWN, -1, 0.0, newest.distance, newest.source, newest.unit_distances, newest.novelty_ratio
            )
        others = np.delete(scores, self._state)
        margin = float(scores[self._state] - others.max()) if others.size else self.switch_cost
        confidence = min(1.0, margin / self.switch_cost)
        return Decision(
            self.unit_names[self._unit], self._unit, confidence, newest.distance, newest.source, newest.unit_distances,
            newest.novelty_ratio,
        )  # fmt: skip
