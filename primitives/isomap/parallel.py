"""How many threads a fit uses, and from what size sharing the geodesics pays.

A fit's parallel work runs in threads of this process: the geodesics' compiled Dijkstra
(:mod:`primitives.isomap.dijkstra`) and the neighbour search release the interpreter lock,
and the MDS's products use BLAS threads.
"""

from __future__ import annotations

import os

__all__ = ["PARALLEL_FROM", "resolve_jobs"]

#: Entries of the geodesic result (sources x points) from which sharing its sources over
#: threads pays for starting them. Two threads took Dijkstra from every point of a
#: 256-point graph in 6.1 ms against 8.7 ms in one, of a 1,024-point graph in 94 against 156 ms.
PARALLEL_FROM = 1 << 16


def resolve_jobs(n_jobs: int | None) -> int:
    """Threads for ``n_jobs`` in scikit-learn's convention: None is 1, -1 is every core.

    Raises
    ------
    ValueError
        If ``n_jobs`` is 0 or below -1.
    """
    if n_jobs is None:
        return 1
    if not isinstance(n_jobs, int) or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"n_jobs must be None, -1 or a positive int, got {n_jobs!r}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return cores if n_jobs == -1 else min(n_jobs, cores)
