"""Motion segments and their time normalization, and frame windows for streaming."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "resample", "time_normalize", "window_at", "windows"]


@dataclass(frozen=True)
class Segment:
    """A stretch of one motion.

    Attributes
    ----------
    motion : int
        Index of the motion in the training set.
    start, stop : int
        0-based half-open frame range.
    label : str or None
        Ground truth, when known (used only to name units and to evaluate).
    """

    motion: int
    start: int
    stop: int
    label: str | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.start < self.stop:
            raise ValueError(f"segment range [{self.start}, {self.stop}) is empty or negative")

    @property
    def length(self) -> int:
        """Frames."""
        return self.stop - self.start


def resample(x: np.ndarray, n_samples: int) -> np.ndarray:
    """Linearly resample the rows of ``x`` (n_frames, n_features) to ``n_samples`` rows."""
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"x must be (n_frames >= 1, n_features), got shape {x.shape}")
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples}")
    if x.shape[0] == 1:
        return np.repeat(x, n_samples, axis=0)
    src = np.linspace(0.0, x.shape[0] - 1, n_samples)
    lo = np.floor(src).astype(np.int64)
    hi = np.minimum(lo + 1, x.shape[0] - 1)
    frac = (src - lo)[:, None]
    return x[lo] * (1.0 - frac) + x[hi] * frac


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
