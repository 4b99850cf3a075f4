"""The spatio-temporal neighbourhood graph of ST-Isomap and its geodesic distances.

Edges are the (non-trivial) k-nearest-neighbour pairs plus the adjacent temporal neighbours
(ATN: consecutive points of one sequence). An edge between common temporal neighbours (CTN:
``j`` is a neighbour of ``i`` and the successor of ``j`` is a neighbour of the successor of ``i``,
or likewise for predecessors) is divided by ``c_ctn``; an ATN edge is divided by ``c_atn``.
With both constants 1 and no ATN edges this is the plain Isomap graph.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from primitives.isomap.dijkstra import shortest_paths
from primitives.isomap.neighbors import TREE_FROM, pairwise_sq_distances
from primitives.isomap.parallel import PARALLEL_FROM

__all__ = [
    "DisconnectedGraphWarning",
    "connect_components",
    "geodesics",
    "phase_space",
    "positions",
    "successors",
    "temporal_graph",
]


class DisconnectedGraphWarning(UserWarning):
    """The neighbourhood graph had several components; they were joined by their closest pairs."""


def successors(sequence: np.ndarray) -> np.ndarray:
    """Index of each point's temporal successor within its sequence, ``-1`` at a sequence's end.

    Points of one sequence must be contiguous and in temporal order.
    """
    sequence = np.asarray(sequence)
    nxt = np.arange(1, len(sequence) + 1)
    same = np.zeros(len(sequence), dtype=bool)
    same[:-1] = sequence[1:] == sequence[:-1]
    return np.where(same, nxt, -1)


def positions(sequence: np.ndarray) -> np.ndarray:
    """Each point's index along its sequence (points of one sequence contiguous)."""
    sequence = np.asarray(sequence)
    n = len(sequence)
    starts = np.r_[True, sequence[1:] != sequence[:-1]] if n else np.zeros(0, dtype=bool)
    return np.arange(n) - np.maximum.accumulate(np.where(starts, np.arange(n), 0))


def phase_space(x: np.ndarray, velocity: np.ndarray, w_vel: float, w_cross: float = 0.0) -> np.ndarray:
    """Points in phase space under which Euclidean distance is ``d^2 = z^T W z``.

    With ``z = [x - y, xdot - ydot]`` and ``W = [[I, w_cross I], [w_cross I, w_vel I]]``
    (Jenkins & Matarić 2002, eq. 1-3), ``W = L^T L`` with ``L = [[I, w_cross I], [0, s I]]``,
    ``s = sqrt(w_vel - w_cross^2)``, so the map is ``[x + w_cross xdot, s xdot]``.

    Parameters
    ----------
    x, velocity : ndarray of shape (n, n_features)
    w_vel : float
        Weight of velocity differences (``W22``); must exceed ``w_cross ** 2``.
    w_cross : float, default=0.0
        Position-velocity coupling (``W12 = W21``).
    """
    if x.shape != velocity.shape:
        raise ValueError(f"velocity has shape {velocity.shape}, expected {x.shape} like x")
    if w_vel <= w_cross**2:
        raise ValueError(f"W must be positive definite: w_vel={w_vel} <= w_cross**2={w_cross**2}")
    return np.hstack([x + w_cross * velocity, np.sqrt(w_vel - w_cross**2) * velocity])


def _knn_graph(indices: np.ndarray, distances: np.ndarray, n: int) -> sp.csr_matrix:
    """The symmetric graph of the neighbour edges (``-1`` = none)."""
    rows = np.repeat(np.arange(n), indices.shape[1])
    cols = indices.ravel()
    vals = distances.ravel()
    keep = cols >= 0
    rows, cols, vals = rows[keep], cols[keep], vals[keep]
    # Tiny positive floor: scipy treats explicit zeros as missing edges.
    vals = np.maximum(vals, 1e-12)
    graph = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    return graph.maximum(graph.T).tocsr()


def temporal_graph(
    x: np.ndarray,
    indices: np.ndarray,
    distances: np.ndarray,
    sequence: np.ndarray | None,
    c_ctn: float = 1.0,
    c_atn: float = 1.0,
) -> tuple[sp.csr_matrix, dict[str, int]]:
    """The weighted, symmetric ST-Isomap graph.

    Parameters
    ----------
    x : ndarray of shape (n, n_features)
        The points (for the lengths of ATN edges).
    indices, distances : ndarray of shape (n, k)
        Neighbours from :func:`~primitives.isomap.neighbors.nontrivial_knn` (``-1`` = none).
    sequence : ndarray of shape (n,), optional
        Sequence id per point (contiguous, in time order); ``None``: no temporal structure.
    c_ctn, c_atn : float, default=1.0
        Divisors of CTN and ATN edges (>= 1 strengthens them).

    Returns
    -------
    graph : csr_matrix of shape (n, n)
        Edge lengths; symmetric.
    counts : dict
        ``knn_edges``, ``ctn_edges``, ``atn_edges`` (undirected counts).
    """
    n = x.shape[0]
    if c_ctn <= 0 or c_atn <= 0:
        raise ValueError(f"c_ctn and c_atn must be positive, got {c_ctn} and {c_atn}")
    knn_graph = _knn_graph(indices, distances, n)
    counts = {"knn_edges": int(knn_graph.nnz // 2), "ctn_edges": 0, "atn_edges": 0}
    if sequence is None:
        return knn_graph, counts
    succ = successors(sequence)
    has = succ >= 0
    src = np.flatnonzero(has)
    dst = succ[has]
    adjacency = (knn_graph > 0).astype(np.int8).tocsr()
    if c_ctn != 1.0:
        # S[i, succ(i)] = 1: (S A S^T)[i, j] = A[succ i, succ j]; S^T A S for predecessors.
        shift = sp.coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n)).tocsr()
        succ_adj = shift @ adjacency @ shift.T
        pred_adj = shift.T @ adjacency @ shift
        ctn = adjacency.multiply((succ_adj + pred_adj) > 0).tocsr()
        ctn.eliminate_zeros()
        counts["ctn_edges"] = int(ctn.nnz // 2)
        # CTN edges are divided by c_ctn; the others keep their length.
        knn_graph = knn_graph + knn_graph.multiply(ctn.astype(np.float64) * (1.0 / c_ctn - 1.0))
        knn_graph = sp.csr_matrix(knn_graph)
    atn_len = np.sqrt(np.einsum("ij,ij->i", x[src] - x[dst], x[src] - x[dst]))
    atn_len = np.maximum(atn_len / c_atn, 1e-12)
    counts["atn_edges"] = len(src)
    # An ATN pair that is also a neighbour pair keeps the shorter of its two lengths.
    merged = _min_union(knn_graph.tocoo(), src, dst, atn_len, n)
    return merged, counts


def _min_union(graph: sp.coo_matrix, src: np.ndarray, dst: np.ndarray, lengths: np.ndarray, n: int) -> sp.csr_matrix:
    """``graph`` plus the symmetric edges ``src - dst``, the shorter length where both exist."""
    rows = np.concatenate([graph.row, src, dst])
    cols = np.concatenate([graph.col, dst, src])
    vals = np.concatenate([graph.data, lengths, lengths])
    order = np.lexsort((vals, cols, rows))
    rows, cols, vals = rows[order], cols[order], vals[order]
    first = np.ones(len(rows), dtype=bool)
    first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
    return sp.csr_matrix((vals[first], (rows[first], cols[first])), shape=(n, n))


def _join(graph: sp.csr_matrix, src: np.ndarray, dst: np.ndarray, lengths: np.ndarray, n: int) -> sp.csr_matrix:
    """:func:`_min_union` for edges that join different components, which ``graph`` cannot hold
    already: only the few new edges are sorted (a pair found twice keeps the shorter length),
    then added to ``graph``. The same matrix, without sorting all of ``graph``'s edges again
    (1.2 s a round at 100,000 points)."""
    empty = sp.coo_matrix((n, n))
    return (sp.csr_matrix(graph) + _min_union(empty, src, dst, lengths, n)).tocsr()


def connect_components(
    graph: sp.csr_matrix,
    x: np.ndarray,
    jobs: int = 1,
    nearest: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[sp.csr_matrix, int]:
    """Join a disconnected graph's components by their closest point pairs.

    Below :data:`~primitives.isomap.neighbors.TREE_FROM` points, the smallest component is
    joined to its closest point outside, one component at a time (exact, all pairwise
    distances). From there on, in rounds (Borůvka's): every component is joined to the nearest
    point of another component among its points' 15 nearest others (a component with no such
    point is left to the others); when no component has one, every component is joined to
    the component nearest to a sample of up to 64 of its points (fewer beyond 256
    components), by a pair of the two that is closest from both sides (not always the
    closest pair).

    Warns with :class:`DisconnectedGraphWarning` when there was more than one component.
    ``jobs`` threads share the k-d tree's query. ``nearest``, each point's nearest other points
    and their distances, nearest first (as
    :func:`~primitives.isomap.neighbors.nontrivial_knn_and_nearest` gives them), stands for
    that query when it has at least :data:`JOIN_CANDIDATES` - 1 of them: the same candidates.

    Returns
    -------
    graph : csr_matrix
        Connected.
    n_components : int
        How many components the input had.
    """
    n_comp, labels = connected_components(graph, directed=False)
    if n_comp == 1:
        return graph, 1
    warnings.warn(
        f"the neighbourhood graph has {n_comp} connected components; joining them by their "
        "closest point pairs (consider a larger n_neighbors)",
        DisconnectedGraphWarning,
        stacklevel=3,
    )
    if x.shape[0] >= TREE_FROM:
        return _join_in_rounds(graph, x, labels, jobs, nearest), n_comp
    graph = graph.tolil()
    current, labels = n_comp, labels.copy()
    while current > 1:
        sizes = np.bincount(labels)
        smallest = int(np.argmin(np.where(sizes > 0, sizes, np.iinfo(np.int64).max)))
        inside = np.flatnonzero(labels == smallest)
        outside = np.flatnonzero(labels != smallest)
        a, b, length = _closest_pair(x[inside], x[outside])
        i, j = int(inside[a]), int(outside[b])
        length = max(length, 1e-12)
        graph[i, j] = length
        graph[j, i] = length
        labels[labels == smallest] = labels[j]
        current -= 1
    return graph.tocsr(), n_comp


#: Neighbours per point (itself included) among which a component looks for its nearest other component.
JOIN_CANDIDATES = 16
#: Points per component that stand for it when its neighbours are all its own.
_REPRESENTATIVES = 64
#: The most neighbours the representatives' search looks for in all (representatives times
#: their neighbours): beyond 256 components each has fewer than :data:`_REPRESENTATIVES` (at
#: least :data:`_FEWEST_REPRESENTATIVES`), so that the search grows with the components' count
#: no faster than its square root.
_REPRESENTATIVE_BUDGET = 2**20
_FEWEST_REPRESENTATIVES = 8


def _join_in_rounds(
    graph: sp.csr_matrix,
    x: np.ndarray,
    labels: np.ndarray,
    jobs: int = 1,
    nearest: tuple[np.ndarray, np.ndarray] | None = None,
) -> sp.csr_matrix:
    """:func:`connect_components` for many points: Borůvka rounds over every point's nearest
    others (``nearest``, else one k-d tree query)."""
    n = x.shape[0]
    if nearest is not None and nearest[0].shape == (n, min(JOIN_CANDIDATES, n) - 1):
        idx, dist = nearest  # a point itself is never of another component: the same candidates
    else:
        dist, idx = cKDTree(x).query(x, k=min(JOIN_CANDIDATES, n), workers=jobs)
    points = np.arange(n)
    while True:
        outside = labels[idx] != labels[:, None]
        has = outside.any(axis=1)
        first = np.argmax(outside, axis=1)
        near = np.where(has, dist[points, first], np.inf)
        # Each component's best candidate: its point with the nearest outside neighbour.
        order = np.lexsort((near, labels))
        heads = order[np.r_[True, labels[order][1:] != labels[order][:-1]]]
        found = heads[np.isfinite(near[heads])]
        if found.size:
            src, dst, length = found, idx[found, first[found]], near[found]
        else:
            src, dst, length = _join_by_representatives(x, labels)
        graph = _join(graph, src, dst, np.maximum(length, 1e-12), n)
        count, labels = connected_components(graph, directed=False)
        if count == 1:
            return graph


def _join_by_representatives(x: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tight components (every point's neighbours its own): each is joined to the component
    nearest to up to :data:`_REPRESENTATIVES` of its points, by :func:`_near_pair`.

    With many components each has fewer representatives (:data:`_REPRESENTATIVE_BUDGET`):
    a representative's search costs as many neighbours as its component has representatives.
    """
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(int(labels.max()) + 2))
    members = [order[a:b] for a, b in itertools.pairwise(bounds)]
    per = int(np.clip(np.sqrt(_REPRESENTATIVE_BUDGET / len(members)), _FEWEST_REPRESENTATIVES, _REPRESENTATIVES))
    reps = np.concatenate([m[np.linspace(0, len(m) - 1, min(len(m), per)).astype(int)] for m in members])
    # Among a representative's per + 1 nearest ones, one is of another component.
    dist, idx = cKDTree(x[reps]).query(x[reps], k=min(per + 1, len(reps)))
    other = labels[reps][idx] != labels[reps][:, None]
    near = np.where(other, dist, np.inf)
    nearest_other = labels[reps][idx[np.arange(len(reps)), np.argmin(near, axis=1)]]
    best = np.min(near, axis=1)
    # The representatives lie in component order: component c's are reps[starts[c]:starts[c + 1]].
    starts = np.concatenate([[0], np.cumsum([min(len(m), per) for m in members])])
    src, dst, length = [], [], []
    for c, inside in enumerate(members):
        mine = np.arange(starts[c], starts[c + 1])
        target = int(nearest_other[mine[np.argmin(best[mine])]])
        a, b, d = _near_pair(x[inside], x[members[target]])
        src.append(int(inside[a]))
        dst.append(int(members[target][b]))
        length.append(d)
    return np.array(src), np.array(dst), np.array(length)


def _near_pair(a: np.ndarray, b: np.ndarray, rounds: int = 8) -> tuple[int, int, float]:
    """A close pair between two large point sets, in time linear in their sizes.

    From the closest pair of representatives, alternately the nearest point of ``b`` to the
    current point of ``a`` and the nearest of ``a`` to that, until neither changes: a pair
    that is closest from both sides (a k-d tree would search across the gap almost
    exhaustively in many dimensions).
    """
    ra = np.linspace(0, len(a) - 1, min(len(a), _REPRESENTATIVES)).astype(int)
    rb = np.linspace(0, len(b) - 1, min(len(b), _REPRESENTATIVES)).astype(int)
    i0, j0, _ = _closest_pair(a[ra], b[rb])
    i, j = int(ra[i0]), int(rb[j0])
    for _ in range(rounds):
        j_new = int(np.argmin(pairwise_sq_distances(a[i : i + 1], b)[0]))
        i_new = int(np.argmin(pairwise_sq_distances(b[j_new : j_new + 1], a)[0]))
        if (i_new, j_new) == (i, j):
            break
        i, j = i_new, j_new
    return i, j, float(np.linalg.norm(a[i] - b[j]))


def _closest_pair(a: np.ndarray, b: np.ndarray) -> tuple[int, int, float]:
    """The closest pair between the rows of ``a`` and of ``b``: their indices and distance.

    All pairwise distances for small sets; a k-d tree over ``b`` when ``a x b`` is large.
    """
    if a.shape[0] * b.shape[0] <= 4_000_000:
        d = pairwise_sq_distances(a, b)
        flat = np.unravel_index(int(np.argmin(d)), d.shape)
        return int(flat[0]), int(flat[1]), float(np.sqrt(d[flat]))
    dist, idx = cKDTree(b).query(a, k=1)
    row = int(np.argmin(dist))
    return row, int(idx[row]), float(dist[row])


def geodesics(graph: sp.csr_matrix, sources: np.ndarray | None = None, jobs: int = 1) -> np.ndarray:
    """Shortest-path lengths from ``sources`` (all points by default) to every point (Dijkstra).

    ``jobs`` threads share the sources when the result has at least
    :data:`~primitives.isomap.parallel.PARALLEL_FROM` entries (the same values; smaller
    results are not worth the threads).

    Returns
    -------
    ndarray of shape (n_sources, n)
    """
    n = graph.shape[0]
    rows = n if sources is None else len(sources)
    # The graph is symmetric: its edges taken as directed give the same paths.
    return shortest_paths(graph, sources, jobs if rows * n >= PARALLEL_FROM else 1)
