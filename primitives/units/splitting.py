"""Splitting derived units where their members' labels disagree.

Units derived without the labels are named after their majority label. Where one unit holds
the points of two actions, the minority's points are then recognized as the majority's: a
window of a new motion whose nearest training point is one of them is named wrongly however
near it is. Splitting each unit by its members' labels keeps the derived structure (an action
may still span several units, each with its own primitive) and makes every unit pure.

The rule: each unit becomes one part per label among its members; unlabelled members stay
with the unit's majority part. A part of at least ``min_size`` points is a unit. A smaller one
joins, point by point, the nearest (by centroid) kept part of its label; a label with no part
of ``min_size`` keeps its largest part, so that no action loses all its points.
"""

from __future__ import annotations

import numpy as np

from primitives.units.clustering import relabel_by_size

__all__ = ["split_by_label"]


def split_by_label(points: np.ndarray, units: np.ndarray, labels: np.ndarray, min_size: int) -> np.ndarray:
    """Split every unit into one unit per label among its members (module docstring).

    Parameters
    ----------
    points : ndarray of shape (n, d)
        The coordinates the units were found in.
    units : ndarray of shape (n,) of int
        Unit of each point, from 0.
    labels : ndarray of shape (n,) of int
        Label index of each point, ``-1`` when unlabelled.
    min_size : int
        Smallest part kept as a unit of its own, in points.

    Returns
    -------
    ndarray of shape (n,) of int
        The split units, ids by decreasing size.

    Raises
    ------
    ValueError
        Shapes that disagree, a negative unit, or ``min_size`` below 1.
    """
    points = np.asarray(points, dtype=np.float64)
    units = np.asarray(units, dtype=np.int64)
    labels = np.asarray(labels, dtype=np.int64)
    n = units.shape[0]
    if points.ndim != 2 or points.shape[0] != n or labels.shape != (n,):
        raise ValueError(f"points {points.shape}, units {units.shape} and labels {labels.shape} must have n={n} rows")
    if n == 0:
        return units.copy()
    if units.min() < 0:
        raise ValueError("units must be non-negative")
    if min_size < 1:
        raise ValueError(f"min_size must be at least 1, got {min_size}")
    parts, part_label = _parts(units, labels)
    kept = _kept_parts(parts, part_label, min_size)
    out = parts.copy()
    for label in np.unique(labels[labels >= 0]):
        targets = [p for p in kept if part_label[p] == label]
        centroids = np.stack([points[parts == p].mean(axis=0) for p in targets])
        moving = np.flatnonzero((labels == label) & ~np.isin(parts, targets))
        if moving.size:
            d2 = ((points[moving, None, :] - centroids[None, :, :]) ** 2).sum(axis=2)
            out[moving] = np.asarray(targets)[d2.argmin(axis=1)]
    return relabel_by_size(out)


def _parts(units: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A part id for each point (its unit and label; unlabelled points take their unit's majority
    label), and each part's label (-1 for a unit without labelled members)."""
    effective = labels.copy()
    for unit in np.unique(units):
        members = units == unit
        known = labels[members & (labels >= 0)]
        if known.size:
            effective[members & (labels < 0)] = np.bincount(known).argmax()
    rows, parts = np.unique(np.stack([units, effective], axis=1), axis=0, return_inverse=True)
    return parts.reshape(-1), rows[:, 1]


def _kept_parts(parts: np.ndarray, part_label: np.ndarray, min_size: int) -> list[int]:
    """Parts that stay units: those of ``min_size`` points, and each label's largest where it has none."""
    sizes = np.bincount(parts)
    kept: list[int] = []
    for label in np.unique(part_label):
        members = np.flatnonzero(part_label == label).tolist()
        big = [p for p in members if sizes[p] >= min_size]
        # Units without any label are not split, so their parts all stay.
        kept.extend(members if label < 0 else big or [max(members, key=lambda p: sizes[p])])
    return kept
