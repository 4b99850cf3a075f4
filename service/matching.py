"""Matching behavior primitives over a performer's stream of recognized actions (paper section 7).

The matcher follows the current behavior while each new action is one of its actions, reached
by a transition it has (or the same action again). Otherwise it ends that behavior and starts
the coherent behavior that contains the new action (the largest, when several do).
``progress`` is the share of the behavior's actions seen in the current run; ``confidence`` the
share of the run's steps that were known transitions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from primitives.synthesis.behavior import BehaviorPrimitive

__all__ = ["BehaviorMatcher", "Match"]


@dataclass(frozen=True)
class Match:
    """A change in the matched behavior."""

    phase: str  # "start", "progress" or "end"
    behavior: BehaviorPrimitive
    progress: float
    actions_done: int
    confidence: float


@dataclass
class BehaviorMatcher:
    """Follows one performer's action stream through the vocabulary's behaviors."""

    behaviors: list[BehaviorPrimitive]
    current: BehaviorPrimitive | None = None
    run: list[int] = field(default_factory=list)
    known_steps: int = 0

    def __post_init__(self) -> None:
        self.behaviors = [b for b in self.behaviors if b.coherent]

    def _step_known(self, behavior: BehaviorPrimitive, a: int, b: int) -> bool:
        if a == b:
            return True
        i, j = behavior.actions.index(a), behavior.actions.index(b)
        return bool(behavior.transitions[i, j] > 0)

    def _match(self, phase: str) -> Match:
        assert self.current is not None
        seen = len(set(self.run) & set(self.current.actions))
        steps = max(1, len(self.run) - 1)
        confidence = self.known_steps / steps if len(self.run) > 1 else 0.5
        return Match(phase, self.current, seen / len(self.current.actions), len(self.run), min(1.0, confidence))

    def push(self, unit: int) -> list[Match]:
        """A new action began (unit id, ``-1`` for unknown); returns what changed."""
        out: list[Match] = []
        current = self.current
        if current is not None and unit in current.actions and self.run:
            if self._step_known(current, self.run[-1], unit):
                self.known_steps += 1
            self.run.append(unit)
            out.append(self._match("progress"))
            return out
        if current is not None:
            out.append(self._match("end"))
            self.current, self.run, self.known_steps = None, [], 0
        candidates = [b for b in self.behaviors if unit in b.actions]
        if candidates:
            self.current = max(candidates, key=lambda b: b.size)
            self.run = [unit]
            out.append(self._match("start"))
        return out
