"""A sliding window's reduced descriptor as three fixed matrix products (the live path's math).

A window's reduced descriptor is, for every substructure ``s``,

    ( [resample(X_s) / sqrt(n_samples),  spread * std(X_s)] - mean_s ) @ C_s

(:mod:`primitives.represent.descriptors`, then the substructure's PCA). Once the window is full,
the resampling is a fixed matrix ``R`` (n_samples, length), and all substructures together are

    reduced = vec(R @ X) @ T + std(X) @ S - b

with ``T = C_traj / sqrt(n_samples)`` and ``S = spread * C_spread`` placed in the blocks of their
substructures. The velocity part (differences of consecutive samples) is linear in the samples
too, so it folds into ``T``: sample ``s`` gains ``w (C_vel[s - 1] - C_vel[s]) / sqrt(n_samples -
1)``. (Folding ``R`` into ``T`` would save one product but multiply the matrix read per
decision by ``length / n_samples``; in a live service the caches are cold at every frame, so
fewer bytes touched is faster.)
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from primitives.represent.descriptors import DescriptorSpec
from primitives.represent.features import FeatureLayout
from primitives.represent.pose import FrameLayout, PoseLayout
from primitives.segment.resampling import resample

__all__ = ["EncoderPlan", "resample_matrix"]


@lru_cache(maxsize=1024)
def resample_matrix(n_frames: int, n_samples: int) -> np.ndarray:
    """The matrix ``R`` (n_samples, n_frames) with ``R @ x == resample(x, n_samples)``.

    Resampling is linear in the frames, so ``R`` is the resampling of the identity. Each
    size is built once and shared (read-only): the live path asks for the short windows'
    sizes at every new stream's first frames.
    """
    if n_frames < 1 or n_samples < 1:
        raise ValueError(f"n_frames and n_samples must be >= 1, got {n_frames} and {n_samples}")
    matrix = resample(np.eye(n_frames), n_samples)
    matrix.setflags(write=False)
    return matrix


@dataclass(frozen=True)
class EncoderPlan:
    """What every window of one vocabulary and length shares: the layout and the three matrices.

    A vocabulary's :class:`~primitives.vocab.runtime.Runtime` builds it once per length, and every
    performer's encoder shares it.
    """

    layout: FrameLayout
    feature_slices: list[slice]
    point_slices: list[slice]
    resampling: np.ndarray
    traj: np.ndarray
    spread: np.ndarray
    bias: np.ndarray

    @classmethod
    def build(
        cls,
        layouts: Sequence[FrameLayout],
        reductions: Sequence[tuple[np.ndarray, np.ndarray]],
        spec: DescriptorSpec,
        length: int,
    ) -> EncoderPlan:
        """The plan for windows of ``length`` frames.

        Parameters
        ----------
        layouts : sequence of FeatureLayout
            Each substructure's features, all over one channel list.
        reductions : sequence of (mean, components)
            Each substructure's PCA of descriptors, ``(d - mean) @ components``.
        spec : DescriptorSpec
        length : int
            Window length, frames (>= 1).
        """
        if length < 1:
            raise ValueError(f"length must be >= 1, got {length}")
        if len(layouts) != len(reductions) or not layouts:
            raise ValueError(f"{len(layouts)} layouts but {len(reductions)} reductions")
        # One layout over the bones of every substructure: their features side by side.
        first = layouts[0]
        layout: FrameLayout
        if isinstance(first, PoseLayout):
            layout = PoseLayout.combine([lay for lay in layouts if isinstance(lay, PoseLayout)])
        else:
            rotations = [lay for lay in layouts if isinstance(lay, FeatureLayout)]
            layout = FeatureLayout(first.channels, first.convention, tuple(b for lay in rotations for b in lay.bones))
        sizes = [lay.size for lay in layouts]
        dims = [c.shape[1] for _, c in reductions]
        feature_slices, point_slices = _slices(sizes), _slices(dims)
        n_feat, n_dim = sum(sizes), sum(dims)
        ns = spec.n_samples
        traj = np.zeros((ns, n_feat, n_dim))
        spread = np.zeros((n_feat, n_dim))
        bias = np.zeros(n_dim)
        for (mean, c), fs, ps in zip(reductions, feature_slices, point_slices, strict=True):
            size = fs.stop - fs.start
            traj[:, fs, ps] = c[: ns * size].reshape(ns, size, -1) / np.sqrt(ns)
            spread[fs, ps] = spec.spread_weight * c[ns * size : (ns + 1) * size]
            if spec.velocity_weight > 0:
                # The step from sample s to s + 1 adds to sample s + 1 and takes from sample s.
                step = c[(ns + 1) * size :].reshape(ns - 1, size, -1) * (spec.velocity_weight / np.sqrt(ns - 1))
                traj[1:, fs, ps] += step
                traj[:-1, fs, ps] -= step
            bias[ps] = mean @ c
        return cls(
            layout,
            feature_slices,
            point_slices,
            resample_matrix(length, ns),
            traj.reshape(ns * n_feat, n_dim),
            spread,
            bias,
        )


def _slices(sizes: list[int]) -> list[slice]:
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
