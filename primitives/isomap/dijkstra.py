"""Shortest paths from many sources: Dijkstra compiled, its sources shared by threads.

The kernel is Dijkstra with a 4-ary heap that holds each point once (decrease-key through a
position per point), over the graph's CSR arrays, compiled by Numba without the interpreter
lock. Rows of the result are independent, so a pool of threads takes chunks of sources and
writes their rows into one array. The lengths equal SciPy's Dijkstra's bit for bit (tested).

On the 5,000-point graph of ``bench/isomap_speed.py`` it is 1.2-1.6x as fast as SciPy's in one
thread, and about twice that over two (figures and commands in the README).

Numba is imported when the kernel is first needed (:mod:`primitives.compiled`), and the
compiled kernel is cached on disk after the first run.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import scipy.sparse as sp

from primitives.compiled import compile_kernel

__all__ = ["shortest_paths"]

#: Sources per kernel call: a thread of the pool takes this many at a time.
CHUNK = 64

_kernel: Any = None


def _compiled() -> Any:
    """The compiled kernel, built (or loaded from Numba's cache) on first call.

    Where Numba finds no writeable place for its cache (a read-only installation without a
    writeable home), the kernel is compiled in every process instead (about 2 s).
    """
    global _kernel
    if _kernel is None:
        _kernel = compile_kernel(_rows)
    return _kernel


def _rows(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, sources: np.ndarray, out: np.ndarray) -> None:
    """Dijkstra from each of ``sources`` over the CSR graph; row ``r`` of ``out`` for ``sources[r]``.

    ``heap`` holds the unsettled points reached so far as a 4-ary heap on their tentative
    lengths ``key`` (kept beside them, so that sifting reads one array); ``pos`` is a point's
    place in it, -1 when not reached, -2 when settled.
    """
    n = indptr.shape[0] - 1
    heap = np.empty(n, np.int64)
    key = np.empty(n, np.float64)
    pos = np.empty(n, np.int64)
    for r in range(sources.shape[0]):
        s = sources[r]
        row = out[r]
        row[:] = np.inf
        pos[:] = -1
        row[s] = 0.0
        heap[0] = s
        key[0] = 0.0
        pos[s] = 0
        size = 1
        while size > 0:
            v = heap[0]
            d = key[0]
            pos[v] = -2
            size -= 1
            if size > 0:  # the last point sifts down from the top
                last = heap[size]
                last_key = key[size]
                i = 0
                while True:
                    first = 4 * i + 1
                    if first >= size:
                        break
                    c = first
                    c_key = key[first]
                    for other in range(first + 1, min(first + 4, size)):
                        if key[other] < c_key:
                            c = other
                            c_key = key[other]
                    if c_key < last_key:
                        heap[i] = heap[c]
                        key[i] = c_key
                        pos[heap[i]] = i
                        i = c
                    else:
                        break
                heap[i] = last
                key[i] = last_key
                pos[last] = i
            for e in range(indptr[v], indptr[v + 1]):
                w = indices[e]
                if pos[w] == -2:
                    continue
                nd = d + data[e]
                if nd < row[w]:
                    row[w] = nd
                    i = pos[w]
                    if i == -1:
                        i = size
                        size += 1
                    while i > 0:  # sift up
                        p = (i - 1) >> 2
                        if key[p] > nd:
                            heap[i] = heap[p]
                            key[i] = key[p]
                            pos[heap[i]] = i
                            i = p
                        else:
                            break
                    heap[i] = w
                    key[i] = nd
                    pos[w] = i


def shortest_paths(graph: sp.spmatrix | sp.sparray, sources: np.ndarray | None = None, jobs: int = 1) -> np.ndarray:
    """Shortest-path lengths from ``sources`` (all points by default) along directed edges.

    Parameters
    ----------
    graph : sparse matrix of shape (n, n)
        Non-negative edge lengths; entry (i, j) is the edge from i to j (explicit zeros are
        edges of length 0).
    sources : ndarray of shape (n_sources,), optional
        Point indices in ``[0, n)``.
    jobs : int
        Threads sharing the sources (at least 1).

    Returns
    -------
    ndarray of shape (n_sources, n)
        ``inf`` where a point cannot be reached.

    Raises
    ------
    ValueError
        If ``graph`` is not square, has a negative or non-finite length, a source is out of
        range, or ``jobs`` is below 1.
    """
    csr = sp.csr_matrix(graph, dtype=np.float64)
    n = csr.shape[0]
    if csr.shape != (n, n):
        raise ValueError(f"graph must be square, got shape {csr.shape}")
    if csr.nnz and (not np.all(np.isfinite(csr.data)) or csr.data.min() < 0):
        raise ValueError("graph's edge lengths must be finite and non-negative")
    src = np.arange(n, dtype=np.int64) if sources is None else np.asarray(sources, dtype=np.int64).ravel()
    if src.size and (src.min() < 0 or src.max() >= n):
        raise ValueError(f"sources must be point indices in [0, {n}), got {src.min()}..{src.max()}")
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive int, got {jobs!r}")
    out = np.empty((src.size, n), dtype=np.float64)
    if src.size == 0 or n == 0:
        return out
    kernel = _compiled()
    indptr, indices = csr.indptr.astype(np.int64, copy=False), csr.indices.astype(np.int64, copy=False)
    chunks = -(-src.size // CHUNK)

    def chunk(c: int) -> None:
        rows = slice(c * CHUNK, min(src.size, (c + 1) * CHUNK))
        kernel(indptr, indices, csr.data, src[rows], out[rows])

    if jobs == 1 or chunks == 1:
        kernel(indptr, indices, csr.data, src, out)
    else:
        # The pool's queue hands the chunks out in turn; a kernel's error is raised here.
        with ThreadPoolExecutor(min(jobs, chunks), thread_name_prefix="dijkstra") as pool:
            for _ in pool.map(chunk, range(chunks)):
                pass
    return out
