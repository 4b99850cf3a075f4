"""One rule for choosing among candidates by their inner cross-validation folds.

``--clustering auto`` (:mod:`primitives.evaluation.selection`) and every benchmark that makes a
nested choice (``bench/decoders.py``, ``tune.py``, ``unit_size.py``, ``units_choice.py``) score
each candidate on the inner folds, then take the best mean; among means equal to rounding, the
smallest size (units, a share: what says less), then the first listed. Equal means are the same
held-out recognition, to the frame, so the smaller candidate is taken there.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Choice", "choose", "take"]

#: Means closer than this are equal (they differ by rounding only).
TIE = 1e-12


def take(scores: Mapping[str, float], sizes: Mapping[str, float] | None = None) -> str:
    """The candidate of the best mean score; among equal means the smallest size, then the first.

    Parameters
    ----------
    scores : mapping of str to float
        Each candidate's mean criterion, in the candidates' order.
    sizes : mapping of str to float, optional
        Each candidate's size (the same keys); without them ties go to the first.

    Raises
    ------
    ValueError
        ``scores`` is empty or ``sizes`` does not name the same candidates.
    """
    if not scores or (sizes is not None and set(sizes) != set(scores)):
        named = list(sizes) if sizes is not None else None
        raise ValueError(f"scores and units must name the same candidates, got {list(scores)} and {named}")
    order = list(scores)
    top = max(scores.values())
    tied = [name for name in order if scores[name] >= top - TIE]
    return min(tied, key=lambda name: ((sizes[name] if sizes is not None else 0.0), order.index(name)))


@dataclass(frozen=True)
class Choice:
    """A choice by :func:`choose`: the chosen candidate, every candidate's mean score and size."""

    chosen: str
    means: dict[str, float]
    sizes: dict[str, float] = field(default_factory=dict)


def choose(
    per_fold: Mapping[str, Sequence[float]], sizes: Mapping[str, Sequence[float] | float] | None = None
) -> Choice:
    """The candidate of the best mean over its inner folds, by :func:`take`.

    Parameters
    ----------
    per_fold : mapping of str to sequence of float
        Each candidate's criterion on every inner fold, in the candidates' order.
    sizes : mapping of str to (sequence of float, or float), optional
        Each candidate's size per fold (their mean is taken) or once.

    Raises
    ------
    ValueError
        A candidate has no fold.
    """
    empty = [name for name, values in per_fold.items() if len(values) == 0]
    if empty:
        raise ValueError(f"per_fold: candidate(s) {empty} have no fold")
    means = {name: float(np.mean(values)) for name, values in per_fold.items()}
    mean_sizes = (
        {name: float(np.mean(v)) if isinstance(v, Sequence) else float(v) for name, v in sizes.items()}
        if sizes is not None
        else None
    )
    return Choice(take(means, mean_sizes), means, mean_sizes or {})
