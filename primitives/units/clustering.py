"""Clustering an embedding into action units.

The paper's method (section 4): every point is an axis-aligned box of half-width ``radius``
around its embedding coordinates; points whose boxes overlap are joined, and the connected
groups are the units. Overlaps are found with one-dimensional sweep-and-prune (Cohen, Lin,
Manocha & Ponamgi, I-COLLIDE 1995): sort the box ends along one axis, sweep, keep the pairs
whose intervals overlap, and prune them with the other axes.

Plain box overlap chains actions together through the few frames of a transition, so only
*core* points (whose box overlaps enough others) link; the rest join their nearest unit. The
radius is chosen from the data when not given: the candidate whose partition has the best
silhouette.

k-means (Lloyd, k-means++ start) is the standard alternative kept for comparison.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = [
    "SweepPruneResult",
    "box_overlap_pairs",
    "kmeans",
    "relabel_by_size",
    "silhouette",
    "sweep_and_prune_clusters",
]


def box_overlap_pairs(y: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All pairs ``i < j`` whose boxes ``[y - radius, y + radius]`` overlap in every dimension.

    Sweep-and-prune along the axis of largest spread, pruning with the others.

    Parameters
    ----------
    y : ndarray of shape (n, d)
    radius : float

    Returns
    -------
    i, j : ndarray of int
    """
    if y.ndim != 2:
        raise ValueError(f"y must be 2-D (n, d), got shape {y.shape}")
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    axis = int(np.argmax(y.max(axis=0) - y.min(axis=0))) if y.shape[0] else 0
    order = np.argsort(y[:, axis], kind="stable")
    coord = y[order, axis]
    # Intervals overlap on the sweep axis when their centres are within 2 * radius.
    reach = np.searchsorted(coord, coord + 2.0 * radius, side="right")
    counts = reach - np.arange(len(coord)) - 1
    first = np.repeat(np.arange(len(coord)), counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    second = first + 1 + offsets
    a, b = order[first], order[second]
    keep = np.all(np.abs(y[a] - y[b]) <= 2.0 * radius, axis=1)
    a, b = a[keep], b[keep]
    return np.minimum(a, b), np.maximum(a, b)


def _components(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


class SweepPruneResult:
    """Units found by :func:`sweep_and_prune_clusters`.

    Attributes
    ----------
    labels : ndarray of shape (n,) of int
        Unit per point, 0..n_units-1, numbered by decreasing size.
    radius : float
        Box half-width used.
    min_core : int
        Overlapping boxes a point needed to link others.
    n_units : int
    """

    def __init__(self, labels: np.ndarray, radius: float, min_core: int) -> None:
        self.labels = labels
        self.radius = float(radius)
        self.min_core = int(min_core)
        self.n_units = int(labels.max()) + 1 if len(labels) else 0


def relabel_by_size(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0..k-1 by decreasing group size."""
    values, counts = np.unique(labels, return_counts=True)
    order = values[np.argsort(-counts, kind="stable")]
    mapping = np.empty(labels.max() + 1, dtype=np.int64)
    mapping[order] = np.arange(len(order))
    return mapping[labels]


def _partition(y: np.ndarray, radius: float, min_core: int, min_size: int) -> np.ndarray:
    n = y.shape[0]
    i, j = box_overlap_pairs(y, radius)
    overlaps = np.bincount(np.concatenate([i, j]), minlength=n)
    core = overlaps >= min_core
    keep = core[i] & core[j]
    labels = _components(n, i[keep], j[keep])
    anchored = core & (np.bincount(labels, weights=core)[labels] >= min_size)
    if not anchored.any():
        return np.zeros(n, dtype=np.int64)
    loose = np.flatnonzero(~anchored)
    if loose.size:
        # Points outside the large core groups take the unit of their nearest anchored point.
        anchors = np.flatnonzero(anchored)
        for start in range(0, loose.size, 512):
            part = loose[start : start + 512]
            d = np.abs(y[part][:, None, :] - y[anchors][None, :, :]).max(axis=2)
            labels[part] = labels[anchors[np.argmin(d, axis=1)]]
    return relabel_by_size(labels)


def silhouette(y: np.ndarray, labels: np.ndarray, max_points: int = 2000, seed: int = 0) -> float:
    """Mean silhouette coefficient (Euclidean), on a sample of at most ``max_points`` points."""
    n = y.shape[0]
    idx = np.arange(n) if n <= max_points else np.random.default_rng(seed).choice(n, max_points, replace=False)
    ys, ls = y[idx], labels[idx]
    units = np.unique(ls)
    if len(units) < 2:
        return -1.0
    sq = np.einsum("ij,ij->i", ys, ys)
    d = np.sqrt(np.maximum(sq[:, None] - 2 * ys @ ys.T + sq[None, :], 0.0))
    onehot = (ls[:, None] == units[None, :]).astype(np.float64)
    sums = d @ onehot
    sizes = onehot.sum(axis=0)
    own = np.searchsorted(units, ls)
    rows = np.arange(len(ls))
    a = sums[rows, own] / np.maximum(sizes[own] - 1, 1)
    mean_other = sums / sizes[None, :]
    mean_other[rows, own] = np.inf
    b = mean_other.min(axis=1)
    s = (b - a) / np.maximum(np.maximum(a, b), 1e-300)
    s[sizes[own] <= 1] = 0.0
    return float(s.mean())


def sweep_and_prune_clusters(
    y: np.ndarray,
    radius: float | None = None,
    min_core: int | None = None,
    min_size: int | None = None,
    max_units: int = 40,
    n_candidates: int = 40,
    split_silhouette: float | None = 0.25,
) -> SweepPruneResult:
    """Bounding-box clustering of an embedding (paper section 4).

    Every point is a box of half-width ``radius``; boxes that overlap are found by
    sweep-and-prune. A point whose box overlaps at least ``min_core`` others is a core point;
    overlapping core points are joined, so a thin trail of transition frames cannot chain two
    actions together. Core groups of at least ``min_size`` points are the units; every other
    point joins the unit of its nearest core point (Chebyshev distance).

    Parameters
    ----------
    y : ndarray of shape (n, d)
        Body-level embedding.
    radius : float, optional
        Box half-width. When ``None``, the candidate (``n_candidates`` radii from half the
        median nearest-neighbour gap to half the extent) with the best silhouette among
        partitions of 2 to ``max_units`` units.
    min_core : int, optional
        Default ``max(1, n // 100)``.
    min_size : int, optional
        Default ``max(2, n // 50)``.
    split_silhouette : float or None, default=0.25
        Divisive refinement: each unit of at least ``2 * min_size`` points is clustered again
        the same way, and the split is kept when its silhouette reaches this value (a unit
        that hides distinct groups at a finer scale). ``None``: no refinement.

    Returns
    -------
    SweepPruneResult
    """
    y = np.asarray(y, dtype=np.float64)
    n = y.shape[0]
    if y.ndim != 2 or n == 0:
        raise ValueError(f"y must be (n >= 1, d), got shape {y.shape}")
    # 1% of the points; leave-one-actor-out CV on the HDM05 training actors preferred a floor
    # of 1 to 2 for small vocabularies (mean accuracy 0.70 vs 0.65).
    min_core = max(1, n // 100) if min_core is None else min_core
    min_size = max(2, n // 50) if min_size is None else min_size
    if radius is not None:
        labels = _partition(y, radius, min_core, min_size)
    else:
        labels, radius = _best_partition(y, min_core, min_size, max_units, n_candidates)
    if split_silhouette is not None:
        labels = _refine(y, labels, min_size, max_units, n_candidates, split_silhouette)
    return SweepPruneResult(labels, radius, min_core)


def _refine(
    y: np.ndarray, labels: np.ndarray, min_size: int, max_units: int, n_candidates: int, threshold: float
) -> np.ndarray:
    labels = labels.copy()
    queue = list(range(int(labels.max()) + 1))
    next_label = int(labels.max()) + 1
    while queue:
        unit = queue.pop()
        members = np.flatnonzero(labels == unit)
        if len(members) < 2 * min_size:
            continue
        core = max(1, len(members) // 100)
        inner, _ = _best_partition(y[members], core, min_size, max_units, n_candidates)
        if inner.max() < 1:
            continue
        score = silhouette(y[members], inner)
        if score < threshold or score <= _reference_silhouette(y[members], core, min_size, max_units, n_candidates):
            continue
        for part in range(1, int(inner.max()) + 1):
            labels[members[inner == part]] = next_label
            queue.append(next_label)
            next_label += 1
        queue.append(unit)
    return relabel_by_size(labels)


# Gaussian reference samples a split must beat.
_N_REFERENCES = 5


def _reference_silhouette(y: np.ndarray, min_core: int, min_size: int, max_units: int, n_candidates: int) -> float:
    """Best silhouette the same partitioning reaches on Gaussians of ``y``'s mean and covariance.

    A split is real structure only if it beats what single unimodal groups of the same shape
    give (the idea of the gap statistic, Tibshirani, Walther & Hastie 2001).
    """
    rng = np.random.default_rng(len(y))
    cov = np.cov(y, rowvar=False) + 1e-12 * np.eye(y.shape[1])
    best = -1.0
    for _ in range(_N_REFERENCES):
        reference = rng.multivariate_normal(y.mean(axis=0), cov, size=len(y))
        labels, _ = _best_partition(reference, min_core, min_size, max_units, n_candidates)
        if labels.max() >= 1:
            best = max(best, silhouette(reference, labels))
    return best


def _best_partition(
    y: np.ndarray, min_core: int, min_size: int, max_units: int, n_candidates: int
) -> tuple[np.ndarray, float]:
    """The candidate radius whose partition has the best silhouette."""
    n = y.shape[0]
    best: tuple[float, float, np.ndarray] | None = None
    for r in _candidate_radii(y, n_candidates):
        labels = _partition(y, r, min_core, min_size)
        k = int(labels.max()) + 1
        if not 2 <= k <= max_units:
            continue
        score = silhouette(y, labels)
        if best is None or score > best[0]:
            best = (score, r, labels)
    if best is None:
        return np.zeros(n, dtype=np.int64), float("inf")
    return best[2], best[1]


def _candidate_radii(y: np.ndarray, n_candidates: int) -> np.ndarray:
    n = y.shape[0]
    sample = y[np.random.default_rng(0).choice(n, min(n, 1000), replace=False)]
    gaps = np.abs(sample[:, None, :] - sample[None, :, :]).max(axis=2)
    np.fill_diagonal(gaps, np.inf)
    low = max(float(np.median(gaps.min(axis=1))) / 2.0, 1e-12)
    high = max(float((y.max(axis=0) - y.min(axis=0)).max()) / 2.0, low * 2.0)
    return np.geomspace(low, high, n_candidates)


def kmeans(y: np.ndarray, k: int, seed: int = 0, n_init: int = 10, max_iter: int = 300) -> np.ndarray:
    """k-means with k-means++ seeding; the best of ``n_init`` runs. Returns labels (n,)."""
    y = np.asarray(y, dtype=np.float64)
    n = y.shape[0]
    if not 1 <= k <= n:
        raise ValueError(f"k must be in [1, {n}], got {k}")
    rng = np.random.default_rng(seed)
    best_labels, best_inertia = np.zeros(n, dtype=np.int64), np.inf
    y_sq = np.einsum("ij,ij->i", y, y)
    for _ in range(n_init):
        centres = [y[rng.integers(n)]]
        d2 = np.sum((y - centres[0]) ** 2, axis=1)
        for _ in range(1, k):
            p = d2 / d2.sum() if d2.sum() > 0 else np.full(n, 1.0 / n)
            centres.append(y[rng.choice(n, p=p)])
            d2 = np.minimum(d2, np.sum((y - centres[-1]) ** 2, axis=1))
        c = np.array(centres)
        labels = np.zeros(n, dtype=np.int64)
        for _ in range(max_iter):
            dist = y_sq[:, None] - 2 * y @ c.T + np.einsum("ij,ij->i", c, c)[None, :]
            new = np.argmin(dist, axis=1)
            if np.array_equal(new, labels) and _ > 0:
                break
            labels = new
            for j in range(k):
                members = labels == j
                if members.any():
                    c[j] = y[members].mean(axis=0)
        inertia = float(np.sum((y - c[labels]) ** 2))
        if inertia < best_inertia:
            best_labels, best_inertia = labels, inertia
    return best_labels
