"""Action units by Ward agglomeration of the embedding, the count chosen by silhouette.

Ward's method (Ward 1963) merges, from single points up, the two groups whose union adds the
least within-group variance, so every count from n down to 1 has its partition in one tree
(SciPy's ``linkage``). Where the count is not given, it is the one whose partition has the best
silhouette among 2 to ``max_units`` units, where a group of fewer than ``min_size`` points is
not a unit and its points join the unit of the nearest centre (as sweep-and-prune's small core
groups do): a model-selection criterion on the embedding alone, the labels take no part (they
only name the units afterwards). The same criterion chooses sweep-and-prune's radius.

The tree needs the condensed pairwise distances, n (n - 1) / 2 of them, so the method refuses
more than :data:`MAX_POINTS` points (sweep-and-prune and k-means have no such bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

from primitives.units.clustering import Silhouettes, relabel_by_size

__all__ = ["MAX_POINTS", "WardResult", "ward_clusters"]

#: Most points :func:`ward_clusters` takes (the condensed distances of 20,000 points: 1.6 GB).
MAX_POINTS = 20_000


@dataclass(frozen=True)
class WardResult:
    """Units found by :func:`ward_clusters`.

    Attributes
    ----------
    labels : ndarray of shape (n,) of int
        Unit of each point, ids by decreasing size.
    k : int
        Units found (can be fewer than asked where the tree has ties).
    silhouette : float
        Silhouette of the partition (-1 for a single unit).
    """

    labels: np.ndarray
    k: int
    silhouette: float


def ward_clusters(
    y: np.ndarray,
    k: int | None = None,
    min_size: int = 2,
    max_units: int = 40,
    seed: int = 0,
    min_units: int = 2,
) -> WardResult:
    """Ward agglomeration of ``y`` into ``k`` units, or into the count of best silhouette.

    Parameters
    ----------
    y : ndarray of shape (n, d)
        Body-level embedding, finite.
    k : int, optional
        Units wanted, 1 to n (the tree's partition as it is). When ``None``: the count of
        ``min_units`` to ``max_units`` whose partition has the best silhouette once its groups
        of fewer than ``min_size`` points joined the nearest unit; ties go to the fewer units.
    min_size : int, default=2
    max_units : int, default=40
    seed : int, default=0
        Sample of the silhouette above 2,000 points.
    min_units : int, default=2
        Fewest units the silhouette may choose (the trainer passes the training labels'
        count: a silhouette that prefers two broad units over six exercises is not a
        vocabulary of them). Above ``max_units`` or ``n`` it is capped there.

    Returns
    -------
    WardResult

    Raises
    ------
    ValueError
        ``y`` not (n >= 1, d) and finite, more than :data:`MAX_POINTS` points, or ``k``,
        ``min_size`` or ``max_units`` out of range.
    """
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 2 or y.shape[0] == 0 or not np.isfinite(y).all():
        raise ValueError(f"y must be a finite (n >= 1, d) array, got shape {y.shape}")
    n = y.shape[0]
    if n > MAX_POINTS:
        raise ValueError(f"y has {n} points; Ward agglomeration takes at most {MAX_POINTS} (use sweep-prune or kmeans)")
    if k is not None and not 1 <= k <= n:
        raise ValueError(f"k must be in [1, {n}], got {k}")
    if min_size < 1 or max_units < 2 or min_units < 2:
        raise ValueError(
            f"need min_size >= 1, max_units >= 2 and min_units >= 2, got {min_size}, {max_units} and {min_units}"
        )
    silhouettes = Silhouettes(y, 2000, seed)
    if n == 1 or k == 1:
        return WardResult(np.zeros(n, dtype=np.int64), 1, -1.0)
    tree = linkage(y, method="ward")
    if k is not None:
        labels = relabel_by_size(fcluster(tree, k, criterion="maxclust") - 1)
        return WardResult(labels, int(labels.max()) + 1, silhouettes(labels))
    best: tuple[float, int, np.ndarray] | None = None
    top = min(max_units, n)
    for count in range(min(min_units, top), top + 1):
        labels = relabel_by_size(_absorb(y, fcluster(tree, count, criterion="maxclust") - 1, min_size))
        units = int(labels.max()) + 1
        score = silhouettes(labels)
        if best is None or (score, -units) > (best[0], -best[1]):
            best = (score, units, labels)
    assert best is not None  # n >= 2 here
    return WardResult(best[2], best[1], best[0])


def _absorb(y: np.ndarray, labels: np.ndarray, min_size: int) -> np.ndarray:
    """``labels`` with the points of groups under ``min_size`` in the group of the nearest
    centre among the others (unchanged when no group, or every group, is that large)."""
    sizes = np.bincount(labels)
    big = np.flatnonzero(sizes >= min_size)
    if len(big) in (0, len(sizes)):
        return labels
    centres = np.stack([y[labels == b].mean(axis=0) for b in big])
    small = ~np.isin(labels, big)
    gaps = ((y[small, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    out = labels.copy()
    out[small] = big[gaps.argmin(axis=1)]
    return out
