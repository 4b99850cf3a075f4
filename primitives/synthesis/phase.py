"""Where a performer is within an action: the phase of an observed window along a synthesized trajectory.

A recognizer names an action once it has seen a window of it, so an imitation that starts the
action's primitive from its beginning trails the performer by that window. Matching the newest
observed frames against the primitive's trajectory at the same frame rate gives the frame of the
trajectory the performer has reached; the imitation continues from there.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["align_phase"]


def align_phase(trajectory: np.ndarray, observed: np.ndarray, samples: int = 10) -> int:
    """Index of the trajectory frame matching the newest observed frame, given the frames before it.

    Every end index ``e`` of the trajectory is scored by the squared difference between the
    observed window (shifted by whole turns to the trajectory's) and the trajectory's frames
    ending at ``e``, at up to ``samples`` frames spread over the window, newer frames weighing
    more (weights rising linearly from 1/2 to 1). Before its first frame the
    trajectory is taken to hold its start pose, so a window that reaches back into the previous
    action aligns with the action's beginning.

    Parameters
    ----------
    trajectory : ndarray of shape (n, C)
        Joint angles of the action, degrees, at the observed frame rate.
    observed : ndarray of shape (w, C)
        The newest observed frames, oldest first.
    samples : int, default=10

    Returns
    -------
    int
        In ``[0, n)``.
    """
    trajectory = np.asarray(trajectory, dtype=np.float64)
    observed = np.asarray(observed, dtype=np.float64)
    if trajectory.ndim != 2 or observed.ndim != 2 or trajectory.shape[1] != observed.shape[1]:
        raise ValueError(
            "trajectory and observed must be (n, C) and (w, C) with the same C, "
            f"got {trajectory.shape} and {observed.shape}"
        )
    if trajectory.shape[0] < 1 or observed.shape[0] < 1:
        raise ValueError(f"trajectory and observed need a frame each, got {trajectory.shape} and {observed.shape}")
    # Whole turns first (HDM05's +-3000 degree channels), then plain differences, about the
    # trajectory's mean so that the expanded squares below lose no precision.
    centre = trajectory.mean(axis=0)
    observed = observed - 360.0 * np.round((observed.mean(axis=0) - centre) / 360.0) - centre
    w = observed.shape[0]
    padded = np.vstack([np.repeat(trajectory[:1], w - 1, axis=0), trajectory]) - centre
    rows, weights = _sampled(w, samples)
    # sum_j w_j |p[e + r_j] - o_j|^2 without the constant sum_j w_j |o_j|^2: one matrix product.
    ends = np.arange(trajectory.shape[0])[:, None] + rows[None, :]  # (n, len(rows))
    squares = np.einsum("ic,ic->i", padded, padded)
    products = padded @ (observed[rows] * weights[:, None]).T  # (n + w - 1, len(rows))
    cost = squares[ends] @ weights - 2.0 * products[ends, np.arange(len(rows))].sum(axis=1)
    return int(np.argmin(cost))


@lru_cache(maxsize=64)
def _sampled(w: int, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``samples`` frames of a window of ``w``, evenly spread and always the newest, which
    carry the shape, and their weights (rising from 1/2 to 1 over the window); read-only."""
    rows = np.unique(np.round(np.linspace(0, w - 1, min(w, samples))).astype(np.int64))
    weights = np.linspace(0.5, 1.0, w)[rows]
    rows.flags.writeable = weights.flags.writeable = False
    return rows, weights
