"""Scattered-data interpolation of example motions (paper section 4.1).

Shepard's inverse-distance weighting (Shepard 1968) and radial-basis interpolation with a linear
polynomial part, as in Rose, Cohen & Bodenheimer's "Verbs and Adverbs" (1998): the examples'
values are reproduced exactly at their parameters and blended smoothly between them.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import RBFInterpolator

__all__ = ["RBFInterpolant", "fit_rbf", "shepard_weights"]


def shepard_weights(params: np.ndarray, examples: np.ndarray, power: float = 2.0) -> np.ndarray:
    """Shepard weights of the examples at ``params``.

    Parameters
    ----------
    params : ndarray of shape (d,)
    examples : ndarray of shape (n, d)
    power : float, default=2.0

    Returns
    -------
    ndarray of shape (n,)
        Non-negative, summing to 1; all weight on an example that ``params`` equals.
    """
    if examples.ndim != 2 or params.shape != (examples.shape[1],):
        raise ValueError(f"params has shape {params.shape}, examples {examples.shape}: expected (d,) and (n, d)")
    d = np.sqrt(((examples - params) ** 2).sum(axis=1))
    exact = d < 1e-12
    if exact.any():
        return exact / exact.sum()
    w = d ** (-power)
    return w / w.sum()


class RBFInterpolant:
    """``f(p) = sum_i w_i phi(|p - p_i|) + a`` (``+ B p`` with degree 1), ``phi(r) = r`` (polyharmonic).

    Built by :func:`fit_rbf` around :class:`scipy.interpolate.RBFInterpolator` (kernel
    ``linear``); evaluate one parameter point with :meth:`__call__`.
    """

    def __init__(self, interpolator: RBFInterpolator) -> None:
        self._interpolator = interpolator

    def __call__(self, params: np.ndarray) -> np.ndarray:
        """Interpolated values at ``params`` (d,), shape (n_values,)."""
        return self._interpolator(np.asarray(params, dtype=np.float64)[None, :])[0]


def fit_rbf(params: np.ndarray, values: np.ndarray, smoothing: float = 0.0, degree: int = 0) -> RBFInterpolant:
    """Fit a radial-basis interpolant through (params_i, values_i).

    Parameters
    ----------
    params : ndarray of shape (n, d)
    values : ndarray of shape (n, n_values)
    smoothing : float, default=0.0
        Ridge on the kernel (0: exact interpolation).
    degree : {0, 1}, default=0
        The polynomial part: a constant, or linear as in Rose et al. Measured by leaving one
        instance out of each primitive (``bench/primitive_generalization.py``), the linear part
        extrapolated far off where a unit has few instances for its three parameters (HDM05:
        62 degrees RMS against 30 with a constant) and was no better where it has many (CMU:
        7.2 against 7.1), so the constant is the default.

    Notes
    -----
    The linear part needs ``n >= d + 1`` affinely independent examples. When the system is
    singular (coincident examples), a ridge of 1e-8 times the parameters' spread is added;
    when the examples are affinely dependent or too few, the polynomial part is a constant.
    """
    params = np.asarray(params, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if params.ndim != 2 or values.ndim != 2 or values.shape[0] != params.shape[0]:
        raise ValueError(f"params has shape {params.shape}, values {values.shape}: expected (n, d) and (n, n_values)")
    if degree not in (0, 1):
        raise ValueError(f"degree must be 0 or 1, got {degree}")
    n, d = params.shape
    ridge = max(smoothing, 1e-8 * float(np.ptp(params)) + 1e-12)
    linear = degree == 1 and n >= d + 1
    attempts = [(1, smoothing), (1, ridge), (0, ridge)] if linear else [(0, smoothing), (0, ridge)]
    for degree, amount in attempts[:-1]:
        try:
            return RBFInterpolant(RBFInterpolator(params, values, kernel="linear", degree=degree, smoothing=amount))
        except np.linalg.LinAlgError:
            continue
    degree, amount = attempts[-1]
    return RBFInterpolant(RBFInterpolator(params, values, kernel="linear", degree=degree, smoothing=amount))
