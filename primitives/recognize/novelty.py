"""The relative novelty of a window: how much nearer its nearest action is than the others.

``--novelty distance`` (the default) calls a window ``unknown`` when it lies farther from every
reference point than a threshold. A performer the vocabulary never saw lies farther from
everything, known actions included, and is turned away with it. ``--novelty relative`` asks
instead how much nearer the window's nearest label is than the labels on average:
:func:`relative_novelty` is the nearest label's distance over the mean of all labels' (each
label's distance that of its nearest unit). Scaling every distance by one factor leaves it
unchanged, so a new performer of a known action, with one label clearly nearest, scores low,
while an unseen action, about as far from several labels, scores high. The threshold is
calibrated like the distance's: on the training points' distances to other groups.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["label_distances", "relative_novelty", "unit_labels"]


def unit_labels(labels: Sequence[str]) -> np.ndarray:
    """Each unit's label index, in order of first appearance; ``labels``: each unit's label
    (``base_label`` of its name: units ``Jog`` and ``Jog#2`` share one)."""
    order = list(dict.fromkeys(labels))
    return np.array([order.index(label) for label in labels], dtype=np.int64)


def label_distances(by_unit: np.ndarray, label_of: np.ndarray) -> np.ndarray:
    """Per row of ``by_unit`` (m, n_units), each label's distance: its nearest unit's (``inf``
    for a label without reference points). ``label_of``: :func:`unit_labels`."""
    by_unit = np.atleast_2d(np.asarray(by_unit, dtype=np.float64))
    label_of = np.asarray(label_of, dtype=np.int64)
    if by_unit.ndim != 2 or label_of.shape != (by_unit.shape[1],):
        raise ValueError(f"by_unit {by_unit.shape} and label_of {label_of.shape} do not fit: need (m, n) and (n,)")
    n_labels = int(label_of.max()) + 1 if label_of.size else 0
    out = np.full((by_unit.shape[0], n_labels), np.inf)
    if label_of.size:
        # The units grouped by label, each label's minimum in one call (on the live path).
        order = np.argsort(label_of, kind="stable")
        grouped = label_of[order]
        starts = np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]])
        out[:, grouped[starts]] = np.minimum.reduceat(by_unit[:, order], starts, axis=1)
    return out


def relative_novelty(by_label: np.ndarray) -> np.ndarray:
    """Per row of ``by_label`` (m, n_labels), the nearest label's distance over the mean of the
    labels' (the finite ones): in (0, 1], 1 when every label is as far. A row with fewer than
    two finite labels has no other label to compare with and scores 0."""
    by_label = np.atleast_2d(np.asarray(by_label, dtype=np.float64))
    finite = np.isfinite(by_label)
    counted = finite.sum(axis=1)
    total = np.where(finite, by_label, 0.0).sum(axis=1)
    nearest = np.where(finite, by_label, np.inf).min(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        score = nearest * counted / total
    return np.where((counted >= 2) & (total > 0), score, 0.0)
