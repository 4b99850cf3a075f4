"""Scattered-data interpolation of example motions (paper section 4.1).

Shepard's inverse-distance weighting (Shepard 1968) and radial-basis interpolation with a linear
polynomial part, as in Rose, Cohen & Bodenheimer's "Verbs and Adverbs" (1998): the examples'
values are reproduced exactly at their parameters and blended smoothly between them.
"""

from __future__ import annotations

import numpy as np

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
    """``f(p) = sum_i w_i phi(|p - p_i|) + a + B p`` with ``phi(r) = r`` (a polyharmonic kernel).

    Built by :func:`fit_rbf`; evaluate with :meth:`__call__`.
    """

    def __init__(self, centres: np.ndarray, weights: np.ndarray, poly: np.ndarray) -> None:
        self.centres, self.weights, self.poly = centres, weights, poly

    def __call__(self, params: np.ndarray) -> np.ndarray:
        """Interpolated values at ``params`` (d,), shape (n_values,)."""
        r = np.sqrt(((self.centres - params) ** 2).sum(axis=1))
        return r @ self.weights + np.r_[1.0, params] @ self.poly


def fit_rbf(params: np.ndarray, values: np.ndarray, smoothing: float = 0.0) -> RBFInterpolant:
    """Fit a radial-basis interpolant through (params_i, values_i).

    Parameters
    ----------
    params : ndarray of shape (n, d)
    values : ndarray of shape (n, n_values)
    smoothing : float, default=0.0
        Ridge on the kernel (0: exact interpolation).

    Notes
    -----
    The linear part needs ``n >= d + 1`` affinely independent examples; with fewer, or when the
    system is singular, the least-squares solution is used.
    """
    n, d = params.shape
    if values.shape[0] != n:
        raise ValueError(f"values has {values.shape[0]} rows, params {n}")
    k = np.sqrt(((params[:, None, :] - params[None, :, :]) ** 2).sum(axis=2)) + smoothing * np.eye(n)
    p = np.hstack([np.ones((n, 1)), params])
    system = np.block([[k, p], [p.T, np.zeros((d + 1, d + 1))]])
    rhs = np.vstack([values, np.zeros((d + 1, values.shape[1]))])
    solution = np.linalg.lstsq(system, rhs, rcond=None)[0]
    return RBFInterpolant(params.copy(), solution[:n], solution[n:])
