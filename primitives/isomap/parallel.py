"""Geodesics from many sources, split over worker processes.

SciPy's Dijkstra holds the interpreter lock, so threads do not share its work. The rows of
the geodesic matrix are independent: the processes claim chunks of sources one at a time (a
counter in the shared file's first page, under an ``flock``), so a worker that starts late or
runs slowly takes fewer, and write their rows straight into one shared, file-backed matrix (on
``/dev/shm`` where the system has it), which the caller then owns as an ordinary writeable
array. The result equals the serial computation bit for bit (Dijkstra per source is
deterministic).

The workers are joblib's reusable loky processes: started on first use (fresh interpreters,
safe beside the threads of a test runner or a Zenoh session, unlike ``fork``, and without
re-running the caller's ``__main__``), kept while in use, so only the first parallel fit pays
for starting them.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from joblib.externals.loky import get_reusable_executor
from scipy.sparse.csgraph import dijkstra

__all__ = ["PARALLEL_FROM", "parallel_geodesics", "resolve_jobs", "start_workers"]

#: Entries of the result (sources x points) from which splitting pays for the processes.
PARALLEL_FROM = 1 << 22
#: Sources per Dijkstra call: bounds each process's temporary rows (CHUNK x n float64).
_CHUNK = 128
#: A worker left idle this long exits; the next parallel call starts it again.
_IDLE_SECONDS = 300
#: Bytes before the matrix in the shared file: the claim counter's page.
_HEADER = 4096


def resolve_jobs(n_jobs: int | None) -> int:
    """Processes for ``n_jobs`` in scikit-learn's convention: None is 1, -1 is every core.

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


def start_workers(jobs: int) -> None:
    """Start the ``jobs - 1`` worker processes now, without waiting for them.

    A caller that knows it will need them (a large fit, before its neighbour search) lets
    their start-up overlap its own work.
    """
    if jobs > 1:
        # A function of this module, so that the workers import it (and SciPy) now.
        get_reusable_executor(max_workers=jobs - 1, timeout=_IDLE_SECONDS).submit(resolve_jobs, None)


def _reserved(size: int) -> tuple[int, str]:
    """A new file of ``size`` bytes whose space is allocated: on ``/dev/shm``, else the temp folder.

    Allocating the space up front matters: a sparse file on a full tmpfs (a container's
    64 MB ``/dev/shm``) would kill the process with SIGBUS at the first page written beyond
    it, where a failed allocation is an ``OSError`` (and the caller computes in one process).
    """
    shm = Path("/dev/shm")
    folders = ([str(shm)] if shm.is_dir() and os.access(shm, os.W_OK) else []) + [tempfile.gettempdir()]
    error: OSError | None = None
    for folder in folders:
        handle, path = tempfile.mkstemp(prefix="geodesics-", suffix=".f64", dir=folder)
        try:
            os.posix_fallocate(handle, 0, size)
            return handle, path
        except OSError as exc:
            os.close(handle)
            os.unlink(path)
            error = exc
    assert error is not None
    raise error


def _claim(handle: int, chunks: int) -> int | None:
    """The next chunk no process has taken yet (counted in the file's first 8 bytes), or None."""
    fcntl.flock(handle, fcntl.LOCK_EX)
    try:
        taken = int.from_bytes(os.pread(handle, 8, 0), "little")
        if taken >= chunks:
            return None
        os.pwrite(handle, (taken + 1).to_bytes(8, "little"), 0)
        return taken
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)


def _fill(graph: sp.csr_matrix, sources: np.ndarray, out: np.ndarray, handle: int) -> None:
    """Rows of ``out`` for the chunks of ``sources`` this process claims."""
    chunks = -(-len(sources) // _CHUNK)
    while (chunk := _claim(handle, chunks)) is not None:
        rows = slice(chunk * _CHUNK, min(len(sources), (chunk + 1) * _CHUNK))
        out[rows] = dijkstra(graph, directed=True, indices=sources[rows])


def _fill_shared(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, sources: np.ndarray, path: str, shape: tuple[int, int]
) -> None:
    """In a worker: the chunks of rows it claims of the shared matrix at ``path``."""
    handle = os.open(path, os.O_RDWR)
    try:
        out = np.memmap(path, dtype=np.float64, mode="r+", shape=shape, offset=_HEADER)
        graph = sp.csr_matrix((data, indices, indptr), shape=(shape[1], shape[1]))
        _fill(graph, sources, out, handle)
        del out
    finally:
        os.close(handle)


def parallel_geodesics(graph: sp.csr_matrix, sources: np.ndarray, jobs: int) -> np.ndarray:
    """Shortest-path lengths from ``sources`` to every point, over ``jobs`` processes.

    This process and ``jobs - 1`` workers claim chunks of sources until none is left.

    Parameters
    ----------
    graph : sparse matrix of shape (n, n)
        Symmetric edge lengths.
    sources : ndarray of shape (n_sources,)
    jobs : int
        Processes in all, at least 2.

    Returns
    -------
    ndarray of shape (n_sources, n)
        Writeable float64, backed by a shared file that is already unlinked.
    """
    if jobs < 2:
        raise ValueError(f"jobs must be at least 2, got {jobs}")
    graph = sp.csr_matrix(graph)
    n = graph.shape[0]
    sources = np.asarray(sources, dtype=np.intp)
    shape = (len(sources), n)
    handle, path = _reserved(_HEADER + shape[0] * shape[1] * 8)
    try:
        os.pwrite(handle, (0).to_bytes(8, "little"), 0)
        out = np.memmap(path, dtype=np.float64, mode="r+", shape=shape, offset=_HEADER)
        pool = get_reusable_executor(max_workers=jobs - 1, timeout=_IDLE_SECONDS)
        futures: list[Future[None]] = [
            pool.submit(_fill_shared, graph.indptr, graph.indices, graph.data, sources, path, shape)
            for _ in range(min(jobs - 1, -(-len(sources) // _CHUNK) - 1))
        ]
        _fill(graph, sources, out, handle)
        for future in futures:
            future.result()
    finally:
        os.close(handle)
        os.unlink(path)
    return out.view(np.ndarray)
