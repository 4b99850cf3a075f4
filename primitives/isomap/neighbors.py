"""Nearest neighbours for (spatio-temporal) Isomap, including the non-trivial neighbour test.

A neighbour ``j`` of point ``i`` is *trivial* when it lies on the same sequence within
``window`` points of ``i``: it is close only because it is close in time. Excluding trivial
neighbours, and taking at most one match per stretch of ``2 * window + 1`` points of another
trajectory piece, is what lets separate repetitions of one motion find each other
(Jenkins & Matarić, ICML 2004).

Candidates come from an exact search: all pairwise distances, a block of rows at a time, up to
:data:`TREE_FROM` points; beyond, a k-d tree (SciPy's ``cKDTree``), whose memory grows with
``n * (n_features + candidates)`` instead of ``n`` per row. Both give the same neighbours (up to
the order of exact ties). With ``jobs`` above one, blocks of candidates are searched in that many
threads (NumPy's and BLAS's kernels and the tree's queries release the interpreter lock).
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
from scipy.spatial import cKDTree

from primitives.compiled import kernel_of

__all__ = [
    "TREE_FROM",
    "knn",
    "nearest_other_group",
    "nontrivial_knn",
    "nontrivial_knn_and_nearest",
    "pairwise_sq_distances",
]

# Rows of the distance matrix computed at once: bounds the temporary to _BLOCK x n floats.
_BLOCK = 1024
#: From this many points on, candidates come from a k-d tree, not from all pairwise distances.
TREE_FROM = 8192


def pairwise_sq_distances(a: np.ndarray, b: np.ndarray, b_sq: np.ndarray | None = None) -> np.ndarray:
    """Squared Euclidean distances between the rows of ``a`` and of ``b``.

    Parameters
    ----------
    a : ndarray of shape (n_a, n_features)
    b : ndarray of shape (n_b, n_features)
    b_sq : ndarray of shape (n_b,), optional
        Precomputed ``(b ** 2).sum(1)``.

    Returns
    -------
    ndarray of shape (n_a, n_b)
        Clipped at zero (the expansion ``|a|^2 - 2ab + |b|^2`` can round below it).
    """
    if b_sq is None:
        b_sq = np.einsum("ij,ij->i", b, b)
    d = a @ b.T
    d *= -2.0
    d += np.einsum("ij,ij->i", a, a)[:, None]
    d += b_sq[None, :]
    np.maximum(d, 0.0, out=d)
    return d


def knn(x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest other points of every point (plain Isomap neighbourhoods).

    Returns
    -------
    indices : ndarray of shape (n, k) of int
    distances : ndarray of shape (n, k)
        Euclidean distances, ascending per row.
    """
    return nontrivial_knn(x, k, sequence=None, position=None, window=0)


def nearest_other_group(x: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest point of another group (``inf`` with one group only).

    Exact, however far that point lies: below :data:`TREE_FROM` points from blocks of all
    pairwise distances with the own group masked; beyond, from a k-d tree over every point
    queried for more and more neighbours, and for the points still without another group's
    neighbour among them, from a tree over the other groups' points.

    Parameters
    ----------
    x : ndarray of shape (n, n_features)
    groups : ndarray of shape (n,)
        Any labels that can be compared for equality.

    Returns
    -------
    ndarray of shape (n,)
    """
    x = np.asarray(x, dtype=np.float64)
    groups = np.asarray(groups)
    if x.ndim != 2 or groups.shape != (x.shape[0],):
        raise ValueError(f"x must be (n, n_features) and groups (n,), got {x.shape} and {groups.shape}")
    n = x.shape[0]
    out = np.full(n, np.inf)
    if n == 0 or np.all(groups == groups[0]):
        return out
    if n < TREE_FROM:
        x_sq = np.einsum("ij,ij->i", x, x)
        for start in range(0, n, _BLOCK):
            stop = min(n, start + _BLOCK)
            d = pairwise_sq_distances(x[start:stop], x, x_sq)
            d[groups[start:stop, None] == groups[None, :]] = np.inf
            out[start:stop] = np.sqrt(d.min(axis=1))
        return out
    tree = cKDTree(x)
    todo = np.arange(n)
    k = 16
    while todo.size and k <= 1024:
        dist, idx = tree.query(x[todo], k=min(k, n))
        other = groups[idx] != groups[todo, None]
        found = other.any(axis=1)
        first = other.argmax(axis=1)
        out[todo[found]] = dist[found, first[found]]
        todo = todo[~found]
        k *= 4
    for group in np.unique(groups[todo]):
        rows = todo[groups[todo] == group]
        out[rows] = cKDTree(x[groups != group]).query(x[rows], k=1)[0]
    return out


def _candidates(x: np.ndarray, x_sq: np.ndarray, start: int, stop: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``m`` nearest other points of rows ``start:stop``, nearest first: indices, squared distances."""
    n = x.shape[0]
    d = pairwise_sq_distances(x[start:stop], x, x_sq)
    rows = np.arange(stop - start)
    d[rows, np.arange(start, stop)] = np.inf  # a point is not its own neighbour
    cand = np.argpartition(d, m - 1, axis=1)[:, :m] if m < n else np.tile(np.arange(n), (stop - start, 1))
    cand_d = np.take_along_axis(d, cand, axis=1)
    order = np.argsort(cand_d, axis=1)
    return np.take_along_axis(cand, order, axis=1), np.take_along_axis(cand_d, order, axis=1)


def _tree_candidates(tree: cKDTree, x: np.ndarray, start: int, stop: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_candidates` by a k-d tree over ``x``: indices and squared distances, nearest first."""
    dist, idx = tree.query(x[start:stop], k=m + 1)
    # Drop each row's own point (not always first when points repeat), else its farthest candidate.
    own = idx == np.arange(start, stop)[:, None]
    own[~own.any(axis=1), -1] = True
    keep = np.argsort(own, axis=1, kind="stable")[:, :m]
    return np.take_along_axis(idx, keep, axis=1), np.square(np.take_along_axis(dist, keep, axis=1))


def _pick_rows(
    first: int,
    cand: np.ndarray,
    cand_d: np.ndarray,
    sequence: np.ndarray,
    position: np.ndarray,
    window: int,
    indices: np.ndarray,
    distances: np.ndarray,
    k: int,
) -> None:
    """For rows ``first ...`` of a block of candidates (nearest first): each row's first ``k``
    candidates that are not trivial to it nor to one already taken (compiled where it is run: a
    Python loop per candidate cost a tenth of training's time)."""
    taken_seq = np.empty(k + 1, np.int64)
    taken_pos = np.empty(k + 1, np.int64)
    for r in range(cand.shape[0]):
        i = first + r
        taken_seq[0], taken_pos[0] = sequence[i], position[i]
        count = 0
        for c in range(cand.shape[1]):
            j, dj = cand[r, c], cand_d[r, c]
            if not np.isfinite(dj):
                break
            sj, pj = sequence[j], position[j]
            trivial = False
            for q in range(count + 1):
                if taken_seq[q] == sj and abs(taken_pos[q] - pj) <= window:
                    trivial = True
                    break
            if trivial:
                continue
            indices[i, count] = j
            distances[i, count] = np.sqrt(dj)
            count += 1
            taken_seq[count], taken_pos[count] = sj, pj
            if count == k:
                break


def nontrivial_knn(
    x: np.ndarray,
    k: int,
    sequence: np.ndarray | None,
    position: np.ndarray | None,
    window: int,
    jobs: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest non-trivial neighbours of every point.

    :func:`nontrivial_knn_and_nearest` also keeps each point's nearest points, trivial or not.

    Parameters
    ----------
    x : ndarray of shape (n, n_features)
    k : int
        Neighbours per point.
    sequence : ndarray of shape (n,) of int, optional
        Which sequence (trajectory) each point belongs to.
    position : ndarray of shape (n,) of int, optional
        Each point's index along its sequence.
    window : int
        Points of the same sequence within ``window`` positions of ``i`` are trivial neighbours
        of ``i``; of the remaining candidates, one chosen neighbour excludes the others within
        ``window`` positions of it on its own sequence. ``0`` gives plain k-nearest neighbours.
    jobs : int, default=1
        Threads searching blocks of candidates at once (the same neighbours).

    Returns
    -------
    indices : ndarray of shape (n, k) of int
        ``-1`` where fewer than ``k`` non-trivial neighbours exist.
    distances : ndarray of shape (n, k)
        ``inf`` where ``indices`` is ``-1``.
    """
    indices, distances, _, _ = nontrivial_knn_and_nearest(x, k, sequence, position, window, jobs, 0)
    return indices, distances


def nontrivial_knn_and_nearest(
    x: np.ndarray,
    k: int,
    sequence: np.ndarray | None,
    position: np.ndarray | None,
    window: int,
    jobs: int = 1,
    nearest: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`nontrivial_knn`, and each point's ``nearest`` nearest other points from the same search.

    Joining a graph's components (:func:`~primitives.isomap.graph.connect_components`) looks
    among those for a point of another component; taking them from the neighbour search spares
    a second search over every point, which is most of the joining's time with many points.

    Returns
    -------
    indices, distances : ndarray of shape (n, k)
        As :func:`nontrivial_knn`.
    near_indices : ndarray of shape (n, min(nearest, n - 1)) of int
        Each point's nearest other points, nearest first.
    near_distances : ndarray of shape (n, min(nearest, n - 1))
        Their distances.
    """
    n = x.shape[0]
    k_eff = min(k, n - 1)
    if k_eff < 1:
        raise ValueError(f"need at least 2 points for neighbourhoods, got {n}")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a positive int, got {jobs!r}")
    if not (isinstance(nearest, int) and nearest >= 0):
        raise ValueError(f"nearest must be a non-negative int, got {nearest!r}")
    temporal = window > 0 and sequence is not None and position is not None
    # Candidates per row: enough that k survive the exclusions in the common case.
    m = min(n, (k_eff + 1) * (2 * window + 1) + 1) if temporal else min(n, k_eff + 1)
    n_near = min(nearest, n - 1)
    m = max(m, min(n, n_near + 1))
    indices = np.full((n, k), -1, dtype=np.int64)
    distances = np.full((n, k), np.inf)
    near_indices = np.empty((n, n_near), dtype=np.int64)
    near_distances = np.empty((n, n_near))
    x_sq = np.einsum("ij,ij->i", x, x)
    tree = cKDTree(x) if n >= TREE_FROM and m < n else None
    if temporal:
        assert sequence is not None and position is not None
        seq_of = np.ascontiguousarray(sequence, dtype=np.int64)
        pos_of = np.ascontiguousarray(position, dtype=np.int64)
        pick = kernel_of(_pick_rows)  # before the threads share it

    # Threads share the block's rows, so that the temporaries in memory stay at _BLOCK rows.
    threads = max(1, min(jobs, -(-n // _BLOCK)))
    rows = -(-_BLOCK // threads)

    def block(start: int) -> tuple[np.ndarray, np.ndarray]:
        stop = min(n, start + rows)
        if tree is not None:
            return _tree_candidates(tree, x, start, stop, m)
        return _candidates(x, x_sq, start, stop, m)

    def take(start: int, cand: np.ndarray, cand_d: np.ndarray) -> None:
        stop = start + len(cand)
        if n_near:
            near_indices[start:stop] = cand[:, :n_near]
            near_distances[start:stop] = np.sqrt(cand_d[:, :n_near])
        if not temporal:
            indices[start:stop, :k_eff] = cand[:, :k_eff]
            distances[start:stop, :k_eff] = np.sqrt(cand_d[:, :k_eff])
            return
        pick(start, cand, cand_d, seq_of, pos_of, window, indices, distances, k_eff)

    starts = list(range(0, n, rows))
    if threads == 1:
        for start in starts:
            take(start, *block(start))
        return indices, distances, near_indices, near_distances
    # At most ``threads + 1`` blocks are searched or waiting at once; the oldest is taken first.
    waiting: deque[tuple[int, Future[tuple[np.ndarray, np.ndarray]]]] = deque()
    with ThreadPoolExecutor(threads) as pool:
        for start in starts:
            waiting.append((start, pool.submit(block, start)))
            if len(waiting) > threads:
                first, found = waiting.popleft()
                take(first, *found.result())
        while waiting:
            first, found = waiting.popleft()
            take(first, *found.result())
    return indices, distances, near_indices, near_distances
