"""Time normalization of a stretch of frames, and fixed-stride frame windows."""

from __future__ import annotations

import numpy as np

__all__ = ["resample", "time_normalize", "window_at", "windows"]


def resample(x: np.ndarray, n_samples: int) -> np.ndarray:
    """Linearly resample the rows of ``x`` (n_frames, n_features) to ``n_samples`` rows."""
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"x must be (n_frames >= 1, n_features), got shape {x.shape}")
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples}")
    if x.shape[0] == 1:
        return np.repeat(x, n_samples, axis=0)
    src = _positions(x.shape[0], n_samples)
    lo = np.floor(src).astype(np.int64)
    hi = np.minimum(lo + 1, x.shape[0] - 1)
    frac = (src - lo)[:, None]
    return x[lo] * (1.0 - frac) + x[hi] * frac


def _positions(n_frames: int, n_samples: int) -> np.ndarray:
    """``np.linspace(0, n_frames - 1, n_samples)``, the same values, without linspace's overhead
    (which was most of a short resampling's time on the live command path)."""
    if n_samples == 1:
        return np.zeros(1)
    src = np.arange(n_samples) * ((n_frames - 1) / (n_samples - 1))
    src[-1] = n_frames - 1
    return src


def time_normalize(x: np.ndarray, n_samples: int) -> np.ndarray:
    """A segment's features resampled to ``n_samples`` frames and flattened, shape (n_samples * n_features,)."""
    return resample(x, n_samples).ravel()


def window_at(x: np.ndarray, end: int, n_samples: int, stride: int) -> np.ndarray:
    """The window of ``n_samples`` frames spaced ``stride`` apart ending at frame ``end``.

    Frames before the start repeat the first frame. Returns shape (n_samples * n_features,).
    """
    idx = end - stride * np.arange(n_samples - 1, -1, -1)
    return x[np.maximum(idx, 0)].ravel()


def windows(x: np.ndarray, ends: np.ndarray, n_samples: int, stride: int) -> np.ndarray:
    """:func:`window_at` for every frame in ``ends``, shape (len(ends), n_samples * n_features)."""
    idx = np.asarray(ends)[:, None] - stride * np.arange(n_samples - 1, -1, -1)[None, :]
    return x[np.maximum(idx, 0)].reshape(len(ends), -1)
