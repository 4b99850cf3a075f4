"""Joining units that split one action by performer: merges across the groups of the training data.

A performer's style can weigh more in the embedding than the action does, so one action comes
out as one unit per performer (actor, subject, trial): units that are pure but each made of one
group's points. Their groups are what gives them away: two units whose members come from
(nearly) different groups, and that are each other's nearest such unit, are the same motion
done by different performers more often than two actions of one performer are. This uses the
groups, not the labels.

The rule, repeated until nothing merges: among pairs of units whose group shares overlap by at
most ``1 - share`` (the sum over groups of the smaller of the two shares), take the pairs that
are mutual nearest by centroid distance, keep those closer than ``ratio`` times the sum of the
two units' mean member-to-centroid distances, and merge the closest one.

The groups must be coarser than the units (performers, sessions, trials): where every point or
clip is its own group, any two units have different groups and the rule is proximity alone.
"""

from __future__ import annotations

import numpy as np

from primitives.units.clustering import relabel_by_size

__all__ = ["merge_across_groups"]


def merge_across_groups(
    points: np.ndarray, units: np.ndarray, groups: np.ndarray, ratio: float, share: float = 0.9
) -> tuple[np.ndarray, int]:
    """Merge units of different groups that lie close together (module docstring).

    Parameters
    ----------
    points : ndarray of shape (n, d)
        The coordinates the units were found in.
    units : ndarray of shape (n,) of int
        Unit of each point, from 0.
    groups : ndarray of shape (n,)
        Group of each point (any hashable values).
    ratio : float
        Largest centroid distance of a merge, in units of the two units' summed mean radii.
    share : float, default=0.9
        How apart the two units' groups must be: their group shares overlap by at most
        ``1 - share``.

    Returns
    -------
    units : ndarray of shape (n,) of int
        The merged units, ids by decreasing size.
    merges : int
        Merges made.

    Raises
    ------
    ValueError
        Shapes that disagree, a negative unit, or ``ratio`` or ``share`` out of range.
    """
    points = np.asarray(points, dtype=np.float64)
    units = np.asarray(units)
    groups = np.asarray(groups)
    if points.ndim != 2 or units.shape != (points.shape[0],) or groups.shape != units.shape:
        raise ValueError(
            f"points must be (n, d) with units and groups of shape (n,), got {points.shape}, {units.shape}, "
            f"{groups.shape}"
        )
    if units.size and units.min() < 0:
        raise ValueError("units must be non-negative ids")
    if not ratio > 0:
        raise ValueError(f"ratio must be > 0, got {ratio}")
    if not 0 < share <= 1:
        raise ValueError(f"share must be in (0, 1], got {share}")
    units = units.astype(np.int64)
    _, group_ids = np.unique(groups, return_inverse=True)
    merges = 0
    while True:
        ids = np.unique(units)
        if len(ids) < 2:
            break
        member = units[None, :] == ids[:, None]
        sizes = member.sum(axis=1)
        centroids = (member @ points) / sizes[:, None]
        radii = np.array([np.linalg.norm(points[m] - c, axis=1).mean() for m, c in zip(member, centroids, strict=True)])
        shares = np.stack([np.bincount(group_ids[m], minlength=group_ids.max() + 1) for m in member]) / sizes[:, None]
        overlap = np.minimum(shares[:, None, :], shares[None, :, :]).sum(axis=2)
        distance = np.linalg.norm(centroids[:, None, :] - centroids[None, :, :], axis=2)
        apart = np.where((overlap <= 1 - share + 1e-12) & ~np.eye(len(ids), dtype=bool), distance, np.inf)
        nearest = apart.argmin(axis=1)
        best: tuple[float, int, int] | None = None
        for i, j in enumerate(nearest.tolist()):
            d = apart[i, j]
            if i < j and nearest[j] == i and np.isfinite(d) and d <= ratio * (radii[i] + radii[j]):
                if best is None or d < best[0]:
                    best = (float(d), i, j)
        if best is None:
            break
        units[units == ids[best[2]]] = ids[best[1]]
        merges += 1
    return relabel_by_size(units), merges
