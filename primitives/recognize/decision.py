"""What the recognizer says about one window or segment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Decision"]


@dataclass(frozen=True)
class Decision:
    """What the recognizer says about one window or segment.

    Attributes
    ----------
    label : str
        Unit name, or ``"unknown"``.
    unit : int
        Unit id, ``-1`` for unknown.
    confidence : float
        Vote share of the unit among the nearest training points, times 0 when unknown.
    distance : float
        Distance to the nearest training point, in units of ``unknown_distance``.
    embedding : ndarray of shape (n_substructures * n_components,)
        Out-of-sample projection, body level.
    """

    label: str
    unit: int
    confidence: float
    distance: float
    embedding: np.ndarray
