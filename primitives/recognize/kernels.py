"""The live recognizer's arithmetic per decision, compiled: frame features, window descriptor, nearest points.

At 120 Hz a performer's decision comes after a pause, with the caches refilled by other work,
and its cost then grows with the number of distinct calls more than with the arithmetic (the
README's "latency floor"). These kernels do one decision's arithmetic in three calls:

- :func:`store_features`: the rotation features of new frames (:class:`FeatureLayout`'s
  27 products of ``(1, cos, sin)`` per bone times its coefficient matrix), written into the
  window's ring buffer (each row twice, ``length`` rows apart);
- :func:`describe`: the window's reduced descriptor ``vec(R @ X) @ T + std(X) @ S - b``
  (:class:`~primitives.represent.window_plan.EncoderPlan`);
- :func:`nearest`: its ``k`` nearest reference points by the same expansion of the squared
  distance as :func:`~primitives.isomap.neighbors.pairwise_sq_distances`.

When an event or a command reads the window's embedding, its out-of-sample projection of one
point is compiled too (:meth:`~primitives.isomap.projection.StackedProjector.project`).

They equal the numpy paths to rounding (tested); the batch path of training keeps numpy.
Compiled on first use (:func:`~primitives.compiled.compile_kernel`), keeping the interpreter
lock: they take microseconds, and giving the lock back would let another thread in for up to
the switch interval.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from primitives.compiled import compile_kernel
from primitives.represent.features import FeatureLayout

__all__ = ["describe", "nearest", "store_features"]

_kernels: dict[str, Any] = {}


def _kernel(name: str) -> Any:
    kernel = _kernels.get(name)
    if kernel is None:
        kernel = _kernels[name] = compile_kernel(globals()[f"_{name}"], release_gil=False)
    return kernel


def store_features(layout: FeatureLayout, frames: np.ndarray, buffer: np.ndarray, first: int) -> None:
    """The features of ``frames`` (n, n_channels) into the ring ``buffer`` (2 L, n_features).

    Frame ``i`` is the stream's frame ``first + i``; it goes to rows ``(first + i) % L`` and
    ``L`` below. Only the newest ``L`` frames are kept, so pass at most ``L``.
    """
    cols, used, monomials, gather, scale = layout.kernel_arrays()
    frames = np.ascontiguousarray(frames, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != len(layout.channels):
        raise ValueError(f"frames has shape {frames.shape}, the layout expects (n_frames, {len(layout.channels)})")
    if buffer.ndim != 2 or buffer.shape[0] % 2 or buffer.shape[1] != layout.size or buffer.dtype != np.float64:
        raise ValueError(f"buffer must be a float64 (2 L, {layout.size}) array, got {buffer.dtype} {buffer.shape}")
    if first < 0:
        raise ValueError(f"first must be >= 0, got {first}")
    _kernel("store")(frames, cols, used, monomials, gather, scale, buffer, first)


def describe(
    window: np.ndarray, resampling: np.ndarray, traj: np.ndarray, spread: np.ndarray, bias: np.ndarray
) -> np.ndarray:
    """The reduced descriptor (n_dims,) of ``window`` (n_frames, n_features): the plan's products."""
    if window.ndim != 2 or resampling.ndim != 2 or bias.ndim != 1:
        raise ValueError(
            f"window and resampling must be 2-d and bias 1-d, got {window.shape}, {resampling.shape}, {bias.shape}"
        )
    n_frames, n_features = window.shape
    n_samples, n_dims = resampling.shape[0], bias.shape[0]
    if (
        n_frames < 1
        or resampling.shape != (n_samples, n_frames)
        or traj.shape != (n_samples * n_features, n_dims)
        or spread.shape != (n_features, n_dims)
    ):
        raise ValueError(
            f"window {window.shape}, resampling {resampling.shape}, traj {traj.shape}, spread {spread.shape} "
            f"and bias {bias.shape} do not fit: need (n, f), (s, n), (s f, d), (f, d) and (d,) with n >= 1"
        )
    out = np.empty(n_dims)
    _kernel("describe")(window, resampling, traj, spread, bias, out)
    return out


def nearest(point: np.ndarray, columns: np.ndarray, sq: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` reference points nearest ``point`` (d,), nearest first.

    ``columns``: the reference points as the columns of a C-ordered (d, m) array
    (:attr:`~primitives.vocab.runtime.Reference.columns`); ``sq``: their squared norms.
    Returns their indices and squared distances (clipped at zero, as the expansion can round
    below it); of equal distances the lower index first.
    """
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if columns.ndim != 2 or point.shape != (columns.shape[0],) or sq.shape != (columns.shape[1],) or not sq.size:
        raise ValueError(
            f"point {point.shape}, columns {columns.shape} and sq {sq.shape} do not fit: "
            "need (d,), (d, m) and (m,) with m >= 1"
        )
    k = min(k, columns.shape[1])
    index, d2 = np.empty(k, np.int64), np.empty(k)
    _kernel("nearest")(point, columns, sq, index, d2)
    return index, d2


def _store(
    frames: np.ndarray,
    cols: np.ndarray,
    used: np.ndarray,
    monomials: np.ndarray,
    gather: np.ndarray,
    scale: np.ndarray,
    buffer: np.ndarray,
    first: int,
) -> None:
    length = buffer.shape[0] // 2
    n_bones = cols.shape[0]
    basis = np.empty((3, 3))
    products = np.empty(27)
    flat = np.empty(9 * n_bones)
    for f in range(frames.shape[0]):
        for b in range(n_bones):
            for s in range(3):
                angle = np.deg2rad(frames[f, cols[b, s]]) if used[b, s] else 0.0
                basis[s, 0] = 1.0
                basis[s, 1] = np.cos(angle)
                basis[s, 2] = np.sin(angle)
            q = 0
            for p0 in range(3):
                for p1 in range(3):
                    for p2 in range(3):
                        products[q] = basis[0, p0] * basis[1, p1] * basis[2, p2]
                        q += 1
            for e in range(9):
                acc = 0.0
                for q in range(27):
                    acc += monomials[b, e, q] * products[q]
                flat[9 * b + e] = acc
        row = (first + f) % length
        for g in range(gather.shape[0]):
            value = flat[gather[g]] * scale[g]
            buffer[row, g] = value
            buffer[row + length, g] = value


def _describe(
    window: np.ndarray, resampling: np.ndarray, traj: np.ndarray, spread: np.ndarray, bias: np.ndarray, out: np.ndarray
) -> None:
    # The loops run along rows, the innermost over contiguous entries, so that they vectorize.
    n_frames, n_features = window.shape
    n_samples, n_dims = resampling.shape[0], bias.shape[0]
    samples = np.zeros((n_samples, n_features))
    mean = np.zeros(n_features)
    for t in range(n_frames):
        for f in range(n_features):
            mean[f] += window[t, f]
        for s in range(n_samples):
            weight = resampling[s, t]
            for f in range(n_features):
                samples[s, f] += weight * window[t, f]
    var = np.zeros(n_features)
    for f in range(n_features):
        mean[f] /= n_frames
    for t in range(n_frames):
        for f in range(n_features):
            x = window[t, f] - mean[f]
            var[f] += x * x
    for d in range(n_dims):
        out[d] = -bias[d]
    for s in range(n_samples):
        for f in range(n_features):
            sample = samples[s, f]
            row = s * n_features + f
            for d in range(n_dims):
                out[d] += sample * traj[row, d]
    for f in range(n_features):
        std = np.sqrt(var[f] / n_frames)
        for d in range(n_dims):
            out[d] += std * spread[f, d]


def _nearest(point: np.ndarray, columns: np.ndarray, sq: np.ndarray, index: np.ndarray, d2: np.ndarray) -> None:
    # ``columns``: the reference points as columns (d, m), so the products run along rows.
    k = index.shape[0]
    n_dims, m = columns.shape
    own = 0.0
    for d in range(n_dims):
        own += point[d] * point[d]
    dots = np.zeros(m)
    for d in range(n_dims):
        weight = point[d]
        for i in range(m):
            dots[i] += weight * columns[d, i]
    for j in range(k):
        d2[j] = np.inf
        index[j] = -1
    for i in range(m):
        value = max(own - 2.0 * dots[i] + sq[i], 0.0)
        if value < d2[k - 1]:
            j = k - 1
            while j > 0 and d2[j - 1] > value:
                d2[j] = d2[j - 1]
                index[j] = index[j - 1]
                j -= 1
            d2[j] = value
            index[j] = i
