"""Agreement between a partition and labels (ARI, NMI, Hungarian-matched accuracy, macro-F1); AUROC of a score."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import rankdata

#: Labels of points: a sequence or a 1-D array.
Labels = Sequence[object] | np.ndarray

__all__ = [
    "adjusted_rand_index",
    "auroc",
    "contingency",
    "hungarian_accuracy",
    "macro_f1",
    "normalized_mutual_information",
]


def contingency(a: Labels, b: Labels) -> np.ndarray:
    """Counts of each (a, b) value pair, shape (n_values_a, n_values_b)."""
    if len(a) != len(b):
        raise ValueError(f"a and b differ in length: {len(a)} vs {len(b)}")
    _, ai = np.unique(np.asarray(a, dtype=str), return_inverse=True)
    _, bi = np.unique(np.asarray(b, dtype=str), return_inverse=True)
    table = np.zeros((ai.max() + 1 if len(ai) else 0, bi.max() + 1 if len(bi) else 0))
    np.add.at(table, (ai, bi), 1)
    return table


def adjusted_rand_index(a: Labels, b: Labels) -> float:
    """Adjusted Rand index (Hubert & Arabie 1985): 1 for identical partitions, ~0 for chance."""
    table = contingency(a, b)
    n = table.sum()
    if n < 2:
        return 1.0

    def pairs(x: np.ndarray) -> float:
        return float(np.sum(x * (x - 1) / 2))

    index = pairs(table)
    rows, cols = pairs(table.sum(axis=1)), pairs(table.sum(axis=0))
    expected = rows * cols / (n * (n - 1) / 2)
    maximum = (rows + cols) / 2
    if maximum == expected:
        return 1.0
    return (index - expected) / (maximum - expected)


def hungarian_accuracy(truth: Labels, predicted: Labels) -> float:
    """Accuracy after matching predicted clusters to true labels one to one (Kuhn's Hungarian method).

    Each label takes at most one cluster and each cluster at most one label, the matching that
    agrees on the most items; items of unmatched clusters count as wrong. Unlike majority
    naming, splitting a label over many clusters cannot raise it: the temporal action
    segmentation literature's "MoF" with Hungarian matching.
    """
    table = contingency(truth, predicted)
    n = table.sum()
    if n == 0:
        return float("nan")
    rows, cols = linear_sum_assignment(table, maximize=True)
    return float(table[rows, cols].sum() / n)


def normalized_mutual_information(a: Labels, b: Labels) -> float:
    """Mutual information over the arithmetic mean of the entropies (scikit-learn's default)."""
    table = contingency(a, b)
    n = table.sum()
    p = table / n
    pa, pb = p.sum(axis=1), p.sum(axis=0)
    nz = p > 0
    mi = float(np.sum(p[nz] * np.log(p[nz] / np.outer(pa, pb)[nz])))
    ha = -float(np.sum(pa[pa > 0] * np.log(pa[pa > 0])))
    hb = -float(np.sum(pb[pb > 0] * np.log(pb[pb > 0])))
    if ha == 0 and hb == 0:
        return 1.0
    return mi / max((ha + hb) / 2, 1e-300)


def macro_f1(truth: Labels, predicted: Labels) -> float:
    """Unweighted mean F1 over the true classes."""
    truth_a, pred_a = np.asarray(truth, dtype=str), np.asarray(predicted, dtype=str)
    scores = []
    for label in np.unique(truth_a):
        tp = float(np.sum((truth_a == label) & (pred_a == label)))
        fp = float(np.sum((truth_a != label) & (pred_a == label)))
        fn = float(np.sum((truth_a == label) & (pred_a != label)))
        scores.append(0.0 if tp == 0 else 2 * tp / (2 * tp + fp + fn))
    return float(np.mean(scores)) if scores else 0.0


def auroc(scores: Sequence[float] | np.ndarray, positive: Sequence[bool] | np.ndarray) -> float | None:
    """Area under the ROC curve of ``scores`` for telling ``positive`` from the rest.

    The probability that a random positive scores higher than a random negative (ties count
    half): the Mann-Whitney statistic from the ranks. ``None`` without positives or negatives.
    """
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(positive, dtype=bool)
    if s.shape != y.shape or s.ndim != 1:
        raise ValueError(f"scores {s.shape} and positive {y.shape} must be 1-D of one length")
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    ranks = rankdata(s)
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))
