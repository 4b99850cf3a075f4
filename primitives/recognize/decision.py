"""What the recognizer says about one window or segment."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["Decision"]


@dataclass(frozen=True)
class Decision:
    """What the recognizer says about one window or segment.

    Attributes
    ----------
    label : str
        Unit name, or ``"unknown"``.
    unit : int
        Unit id, ``-1`` for unknown.
    confidence : float
        Vote share of the unit among the nearest training points, times 0 when unknown.
    distance : float
        Distance to the nearest training point, in units of ``unknown_distance``.
    source : ndarray of shape (n_substructures * n_components,), or a function returning it
        The embedding, or how to compute it: the recognizer projects a window only when its
        :attr:`embedding` is read (for an event's parameters or a command), not at every decision.
    unit_distances : ndarray of shape (n_units,), optional
        Distance to each unit's nearest reference point, in units of ``unknown_distance``
        (``inf`` for a unit without reference points); when the decoder asked for them.
    novelty_ratio : float, optional
        The window's novelty by the vocabulary's rule over that rule's threshold (above 1:
        ``unknown``), where the rule is not the distance's (``--novelty relative``, a novelty
        source); the evidence decoders weigh ``unknown`` by it (:class:`EvidenceDecoder
        <primitives.recognize.decoding.EvidenceDecoder>`). ``None`` under the distance rule,
        whose ratio is :attr:`distance`.
    """

    label: str
    unit: int
    confidence: float
    distance: float
    source: np.ndarray | Callable[[], np.ndarray] = field(repr=False)
    unit_distances: np.ndarray | None = field(default=None, repr=False, compare=False)
    novelty_ratio: float | None = field(default=None, repr=False, compare=False)

    @cached_property
    def embedding(self) -> np.ndarray:
        """Out-of-sample projection, body level, shape (n_substructures * n_components,)."""
        return self.source() if callable(self.source) else self.source

    @property
    def rule_novelty(self) -> float:
        """The window's novelty over its rule's threshold, whatever the rule (above 1:
        ``unknown``): :attr:`novelty_ratio`, or under the distance rule :attr:`distance`."""
        return self.distance if self.novelty_ratio is None else self.novelty_ratio
