"""Automatic segmentation: where to cut a motion when no boundaries are given.

``velocity_segments`` follows Fod, Matarić & Jenkins (2002): the summed squared joint velocity
of a substructure is low where a movement starts, stops or turns; segments are cut at its local
minima (smoothed, at least ``min_seconds`` apart). ``fixed_windows`` cuts overlapping windows of
one length, for the continuous variant of ST-Isomap.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.ndimage import uniform_filter1d

from primitives.segment.spans import Segment

__all__ = ["fixed_windows", "summed_squared_velocity", "velocity_cuts", "velocity_segments"]


def summed_squared_velocity(features: np.ndarray, fps: float, smooth_seconds: float = 0.1) -> np.ndarray:
    """Smoothed summed squared velocity per frame, shape (n_frames,)."""
    if features.shape[0] < 2:
        return np.zeros(features.shape[0])
    v = np.gradient(features, axis=0) * fps
    ssv = np.einsum("ij,ij->i", v, v)
    width = max(1, round(smooth_seconds * fps))
    return uniform_filter1d(ssv, width, mode="nearest")


def velocity_cuts(ssv: np.ndarray, fps: float, min_seconds: float = 0.4) -> np.ndarray:
    """Frames where ``ssv`` has a local minimum, at least ``min_seconds`` apart (greedy by depth)."""
    n = len(ssv)
    if n < 3:
        return np.zeros(0, dtype=np.int64)
    interior = np.flatnonzero((ssv[1:-1] <= ssv[:-2]) & (ssv[1:-1] < ssv[2:])) + 1
    gap = max(1, round(min_seconds * fps))
    chosen: list[int] = []
    for frame in interior[np.argsort(ssv[interior], kind="stable")]:
        if frame < gap or frame > n - gap:
            continue
        if all(abs(frame - c) >= gap for c in chosen):
            chosen.append(int(frame))
    return np.array(sorted(chosen), dtype=np.int64)


def velocity_segments(
    features: np.ndarray,
    fps: float,
    motion: int = 0,
    start: int = 0,
    label: str | None = None,
    min_seconds: float = 0.4,
) -> list[Segment]:
    """Cut ``features`` (one motion's frames from ``start``) at velocity minima."""
    cuts = velocity_cuts(summed_squared_velocity(features, fps), fps, min_seconds)
    edges = [0, *cuts.tolist(), features.shape[0]]
    return [Segment(motion, start + a, start + b, label) for a, b in itertools.pairwise(edges) if b > a]


def fixed_windows(
    n_frames: int, length: int, hop: int, motion: int = 0, start: int = 0, label: str | None = None
) -> list[Segment]:
    """Windows of ``length`` frames every ``hop`` frames over ``n_frames`` frames from ``start``.

    A range shorter than ``length`` gives one segment covering it.
    """
    if length < 1 or hop < 1:
        raise ValueError(f"length and hop must be >= 1, got {length} and {hop}")
    if n_frames <= length:
        return [Segment(motion, start, start + n_frames, label)]
    ends = list(range(length, n_frames + 1, hop))
    return [Segment(motion, start + e - length, start + e, label) for e in ends]
