"""Classical (Torgerson) MDS of a geodesic distance matrix, exact and with landmarks."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext

import numpy as np
from scipy.linalg import eigh
from scipy.sparse.linalg import eigsh

__all__ = ["classical_mds", "landmark_mds", "top_eigen"]

# Below this size a dense eigendecomposition is faster than ARPACK.
_DENSE_LIMIT = 400


def top_eigen(b: np.ndarray, k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` largest eigenpairs of the symmetric matrix ``b``, descending.

    Returns
    -------
    values : ndarray of shape (k,)
    vectors : ndarray of shape (n, k)
    """
    n = b.shape[0]
    if k >= n:
        raise ValueError(f"cannot take {k} components from {n} points")
    if n <= _DENSE_LIMIT:
        values, vectors = eigh(b, subset_by_index=(n - k, n - 1))
    else:
        v0 = np.random.default_rng(seed).uniform(-1.0, 1.0, n)
        values, vectors = eigsh(b, k=k, which="LA", v0=v0)
    order = np.argsort(values)[::-1]
    values, vectors = values[order], vectors[:, order]
    # A deterministic sign: the largest-magnitude entry of each vector is positive.
    signs = np.sign(vectors[np.argmax(np.abs(vectors), axis=0), np.arange(k)])
    signs[signs == 0] = 1.0
    return values, vectors * signs


#: Rows centred together: a block stays in cache across its passes.
_CENTRE_ROWS = 32


def _double_centre_sq(d: np.ndarray, overwrite: bool = False, jobs: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``B = -1/2 J D^2 J`` and the column means of ``D^2``, computed in place on a copy (or on
    ``d`` itself with ``overwrite``).

    Two sweeps over blocks of :data:`_CENTRE_ROWS` rows (square and sum; centre), each block's
    passes while it is in cache, the blocks shared by ``jobs`` threads (NumPy's kernels release
    the interpreter lock). The column sums add the blocks' partial sums in block order, so the
    result is the same for any ``jobs``.
    """
    b = d if overwrite else d.copy()
    n_rows, n_cols = b.shape
    starts = list(range(0, n_rows, _CENTRE_ROWS))
    partial = np.empty((len(starts), n_cols))
    row_mean = np.empty(n_rows)

    def square(i: int) -> None:
        block = b[starts[i] : starts[i] + _CENTRE_ROWS]
        np.square(block, out=block)
        np.sum(block, axis=1, out=row_mean[starts[i] : starts[i] + len(block)])
        np.sum(block, axis=0, out=partial[i])

    def centre(i: int) -> None:
        block = b[starts[i] : starts[i] + _CENTRE_ROWS]
        block -= col_mean[None, :]
        block -= row_mean[starts[i] : starts[i] + len(block), None]
        block += total
        block *= -0.5

    threads = min(jobs, len(starts))
    with ThreadPoolExecutor(threads) if threads > 1 else nullcontext() as pool:
        run = pool.map if pool is not None else map
        list(run(square, range(len(starts))))
        row_mean /= n_cols
        col_mean = partial.sum(axis=0) / n_rows
        total = col_mean.mean()
        list(run(centre, range(len(starts))))
    return b, col_mean


def classical_mds(
    d: np.ndarray, n_components: int, overwrite: bool = False, jobs: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Embed a full distance matrix.

    Parameters
    ----------
    d : ndarray of shape (n, n)
        Symmetric distances (geodesics).
    n_components : int
    overwrite : bool, default=False
        Centre ``d`` itself (float64, writeable) rather than a copy: the n x n copy was half of
        the exact fit's peak memory.
    jobs : int, default=1
        Threads for the centring (the same result for any number).

    Returns
    -------
    embedding : ndarray of shape (n, n_components)
    eigenvalues : ndarray of shape (n_components,)
        Non-positive ones are kept as reported; their coordinates are zero.
    """
    b, _ = _double_centre_sq(d, overwrite and d.dtype == np.float64 and d.flags.writeable, jobs)
    values, vectors = top_eigen(b, n_components)
    return vectors * np.sqrt(np.maximum(values, 0.0)), values


#: Points triangulated at once by :func:`landmark_mds`.
_TRIANGULATION_BLOCK = 16384


def landmark_mds(d_landmarks: np.ndarray, landmarks: np.ndarray, n_components: int) -> tuple[np.ndarray, np.ndarray]:
    """Landmark MDS (de Silva & Tenenbaum 2003).

    Parameters
    ----------
    d_landmarks : ndarray of shape (n_landmarks, n)
        Geodesics from each landmark to every point.
    landmarks : ndarray of shape (n_landmarks,) of int
        The landmarks' point indices.
    n_components : int

    Returns
    -------
    embedding : ndarray of shape (n, n_components)
    eigenvalues : ndarray of shape (n_components,)
    """
    among = d_landmarks[:, landmarks]
    b, col_mean = _double_centre_sq(among)
    values, vectors = top_eigen(b, n_components)
    positive = np.maximum(values, 1e-12)
    # Triangulation: y = -1/2 L# (delta_x - delta_mu), L# rows v_k / sqrt(lambda_k).
    pinv = (vectors / np.sqrt(positive)).T
    n = d_landmarks.shape[1]
    embedding = np.empty((n, n_components))
    # A block of points at a time: the squared geodesics of all of them would double the memory.
    for start in range(0, n, _TRIANGULATION_BLOCK):
        block = np.square(d_landmarks[:, start : start + _TRIANGULATION_BLOCK])
        block -= col_mean[:, None]
        embedding[start : start + block.shape[1]] = (-0.5 * pinv @ block).T
    embedding[:, values <= 0] = 0.0
    return embedding, values
