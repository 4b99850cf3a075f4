"""Principal component analysis as a plain linear map (used to shorten descriptors)."""

from __future__ import annotations

import numpy as np

__all__ = ["fit_pca"]


def fit_pca(x: np.ndarray, max_components: int, variance: float = 0.99) -> tuple[np.ndarray, np.ndarray]:
    """Mean and principal axes keeping ``variance`` of the variance, at most ``max_components``.

    Parameters
    ----------
    x : ndarray of shape (n, n_features)
    max_components : int
    variance : float, default=0.99

    Returns
    -------
    mean : ndarray of shape (n_features,)
    components : ndarray of shape (n_features, n_kept)
        Project with ``(x - mean) @ components``.
    """
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"x must be (n >= 2, n_features), got shape {x.shape}")
    if not 0.0 < variance <= 1.0:
        raise ValueError(f"variance must be in (0, 1], got {variance}")
    mean = x.mean(axis=0)
    _, s, vt = np.linalg.svd(x - mean, full_matrices=False)
    ratio = np.cumsum(s**2) / max(float(np.sum(s**2)), 1e-300)
    kept = int(np.searchsorted(ratio, variance) + 1)
    kept = max(1, min(kept, max_components, vt.shape[0]))
    return mean, np.ascontiguousarray(vt[:kept].T)
