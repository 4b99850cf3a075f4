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

from collections.abc import Callable

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from primitives.compiled import kernel_of

__all__ = [
    "Silhouettes",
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


#: Up to this many points, :func:`_best_partition` keeps every pairwise Chebyshev distance
#: (n^2 floats: 72 MB at 3,000) and answers every candidate radius from one spanning tree.
_DENSE_UP_TO = 3000


class _Overlaps:
    """The sweep-and-prune partition of ``y`` at any radius, from one minimum spanning tree.

    Boxes of half-width ``r`` overlap exactly when the centres' Chebyshev distance ``d`` is at
    most ``2r``, and a point is a core point when its ``min_core``-th nearest other point is
    within ``2r`` (its *core distance*). Two points are linked at ``r`` when both are core
    and overlap, that is when ``max(d, core_a, core_b) <= 2r``: the mutual reachability
    distance of HDBSCAN (Campello, Moulavi & Sander 2013). The linked groups at any ``r`` are
    then the components of the edges of that distance's minimum spanning tree up to ``2r``,
    so one tree (Prim's, O(n^2)) serves every candidate radius with the same partitions the
    sweep gives.
    """

    def __init__(self, y: np.ndarray, min_core: int) -> None:
        n = y.shape[0]
        # One dimension at a time: the same maxima as over an (n, n, d) array, without it.
        self.distance = np.zeros((n, n))
        for k in range(y.shape[1]):
            np.maximum(self.distance, np.abs(y[:, k, None] - y[None, :, k]), out=self.distance)
        others = self.distance.copy()
        np.fill_diagonal(others, np.inf)
        if 1 <= min_core <= n - 1:
            self.core = np.partition(others, min_core - 1, axis=1)[:, min_core - 1]
        else:
            self.core = np.full(n, np.inf)
        a, b, weight = _spanning_tree(self.distance, self.core)
        order = np.argsort(weight, kind="stable")
        self._a, self._b, self._weight = a[order].tolist(), b[order].tolist(), weight[order]
        self._parent = list(range(n))
        self._joined = 0  # tree edges joined into ``_parent`` so far, lightest first

    def partition(self, radius: float, min_size: int) -> np.ndarray:
        """The labels :func:`_partition` gives at ``radius``."""
        reach = 2.0 * radius
        core = self.core <= reach
        labels = self._components(int(np.searchsorted(self._weight, reach, side="right")))
        return _assign_loose(labels, core, min_size, lambda part, anchors: self.distance[np.ix_(part, anchors)])

    def _components(self, k: int) -> np.ndarray:
        """Components of the ``k`` lightest tree edges, numbered as ``connected_components`` does.

        A union-find kept across calls (the candidate radii come in increasing order), each
        component's root its smallest point, so that numbering roots in order numbers the
        components by their smallest point, as SciPy does.
        """
        if k < self._joined:
            self._parent, self._joined = list(range(len(self._parent))), 0
        parent = self._parent
        for e in range(self._joined, k):
            x, y = self._a[e], self._b[e]
            while parent[x] != x:
                parent[x] = x = parent[parent[x]]
            while parent[y] != y:
                parent[y] = y = parent[parent[y]]
            if x < y:
                parent[y] = x
            elif y < x:
                parent[x] = y
        self._joined = k
        roots = np.array(parent)
        while True:
            up = roots[roots]
            if np.array_equal(up, roots):
                break
            roots = up
        return np.unique(roots, return_inverse=True)[1]


def _spanning_tree(distance: np.ndarray, core: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Prim's minimum spanning tree of ``max(distance, core_a, core_b)``: edges ``a - b`` of ``weight``.

    Infinite weights (points that are never core) stay in the tree as infinite edges.
    """
    n = len(core)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    a, b, weight = np.empty(n - 1, np.int64), np.empty(n - 1, np.int64), np.empty(n - 1)
    # Compiled: its Python loop over the points was a tenth of the training's time.
    prim = kernel_of(_prim_edges)
    prim(np.ascontiguousarray(distance, dtype=np.float64), np.asarray(core, dtype=np.float64), a, b, weight)
    return a, b, weight


def _prim_edges(distance: np.ndarray, core: np.ndarray, a: np.ndarray, b: np.ndarray, weight: np.ndarray) -> None:
    """:func:`_spanning_tree`'s edges into ``a``, ``b``, ``weight``, from point 0, the nearest
    outside point first (the first of equals), as NumPy's ``argmin`` takes it."""
    n = core.shape[0]
    finite_max = np.finfo(np.float64).max
    outside = np.ones(n, dtype=np.bool_)
    outside[0] = False
    best = np.empty(n)
    parent = np.zeros(n, dtype=np.int64)
    for v in range(n):
        best[v] = min(max(max(distance[0, v], core[0]), core[v]), finite_max)
    best[0] = np.inf
    for k in range(n - 1):
        u = 0
        for v in range(1, n):
            if best[v] < best[u]:
                u = v
        a[k], b[k], weight[k] = parent[u], u, best[u]
        outside[u] = False
        best[u] = np.inf
        for v in range(n):
            if outside[v]:
                row = min(max(max(distance[u, v], core[u]), core[v]), finite_max)
                if row < best[v]:
                    best[v] = row
                    parent[v] = u
    for k in range(n - 1):
        if weight[k] >= finite_max:
            weight[k] = np.inf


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
    return _assign_loose(
        labels, core, min_size, lambda part, anchors: np.abs(y[part][:, None, :] - y[anchors][None, :, :]).max(axis=2)
    )


def _assign_loose(
    labels: np.ndarray,
    core: np.ndarray,
    min_size: int,
    chebyshev: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> np.ndarray:
    """Units from linked groups: core groups of ``min_size`` anchor, every other point joins its nearest anchor."""
    n = len(labels)
    anchored = core & (np.bincount(labels, weights=core)[labels] >= min_size)
    if not anchored.any():
        return np.zeros(n, dtype=np.int64)
    loose = np.flatnonzero(~anchored)
    if loose.size:
        anchors = np.flatnonzero(anchored)
        for start in range(0, loose.size, 512):
            part = loose[start : start + 512]
            labels[part] = labels[anchors[np.argmin(chebyshev(part, anchors), axis=1)]]
    return relabel_by_size(labels)


def silhouette(y: np.ndarray, labels: np.ndarray, max_points: int = 2000, seed: int = 0) -> float:
    """Mean silhouette coefficient (Euclidean), on a sample of at most ``max_points`` points."""
    return Silhouettes(y, max_points, seed)(labels)


class Silhouettes:
    """:func:`silhouette` of many partitions of one ``y``: the sample's distances are computed once."""

    def __init__(self, y: np.ndarray, max_points: int = 2000, seed: int = 0) -> None:
        n = y.shape[0]
        self.y = y
        self.idx = np.arange(n) if n <= max_points else np.random.default_rng(seed).choice(n, max_points, replace=False)
        self._distance: np.ndarray | None = None

    def __call__(self, labels: np.ndarray) -> float:
        ls = labels[self.idx]
        units = np.unique(ls)
        if len(units) < 2:
            return -1.0
        if self._distance is None:
            ys = self.y[self.idx]
            sq = np.einsum("ij,ij->i", ys, ys)
            self._distance = np.sqrt(np.maximum(sq[:, None] - 2 * ys @ ys.T + sq[None, :], 0.0))
        return _silhouette_of(self._distance, ls, units)


def _silhouette_of(d: np.ndarray, ls: np.ndarray, units: np.ndarray) -> float:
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
    overlaps = _Overlaps(y, min_core) if n <= _DENSE_UP_TO else None
    scores = Silhouettes(y)
    for r in _candidate_radii(y, n_candidates, None if overlaps is None else overlaps.distance):
        labels = _partition(y, r, min_core, min_size) if overlaps is None else overlaps.partition(r, min_size)
        k = int(labels.max()) + 1
        if not 2 <= k <= max_units:
            continue
        score = scores(labels)
        if best is None or score > best[0]:
            best = (score, r, labels)
    if best is None:
        return np.zeros(n, dtype=np.int64), float("inf")
    return best[2], best[1]


def _candidate_radii(y: np.ndarray, n_candidates: int, distance: np.ndarray | None = None) -> np.ndarray:
    n = y.shape[0]
    chosen = np.random.default_rng(0).choice(n, min(n, 1000), replace=False)
    if distance is not None:  # the Chebyshev distances, already at hand
        gaps = distance[np.ix_(chosen, chosen)]
    else:
        sample = y[chosen]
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
