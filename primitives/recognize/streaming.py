"""The live recognizer's per-frame state: features of the newest frames and their window's descriptor.

A sliding window's reduced descriptor is, for every substructure ``s``,

    ( [resample(X_s) / sqrt(n_samples),  spread * std(X_s)] - mean_s ) @ C_s

(:mod:`primitives.represent.descriptors`, then the substructure's PCA). Once the window is full, the
resampling is a fixed matrix ``R`` (n_samples, length), and all substructures together are

    reduced = vec(R @ X) @ T + std(X) @ S - b

with ``T = C_traj / sqrt(n_samples)`` and ``S = spread * C_spread`` placed in the blocks of their
substructures. One frame costs one feature evaluation for all bones; one decision costs three
small matrix products. (Folding ``R`` into ``T`` would save one product but multiply the matrix
read per decision by ``length / n_samples``; in a live service the caches are cold at every
frame, so fewer bytes touched is faster.) Windows shorter than ``length`` (the first frames of a stream) use
:func:`~primitives.represent.descriptors.window_descriptors` itself. The result equals the batch path
(``Vocabulary.window_points``) to rounding.
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass

import numpy as np

from primitives.represent.features import FeatureLayout
from primitives.segment.resampling import resample
from primitives.vocab.model import Vocabulary

__all__ = ["EncoderPlan", "WindowEncoder", "resample_matrix"]


def resample_matrix(n_frames: int, n_samples: int) -> np.ndarray:
    """The matrix ``R`` (n_samples, n_frames) with ``R @ x == resample(x, n_samples)``.

    Resampling is linear in the frames, so ``R`` is the resampling of the identity.
    """
    if n_frames < 1 or n_samples < 1:
        raise ValueError(f"n_frames and n_samples must be >= 1, got {n_frames} and {n_samples}")
    return resample(np.eye(n_frames), n_samples)


@dataclass(frozen=True)
class EncoderPlan:
    """What every window of one vocabulary and length shares: the layout and the three matrices.

    Built once per (vocabulary, length) by :meth:`of` and shared by every performer's encoder.
    """

    layout: FeatureLayout
    feature_slices: list[slice]
    point_slices: list[slice]
    resampling: np.ndarray
    traj: np.ndarray
    spread: np.ndarray
    bias: np.ndarray

    @classmethod
    def of(cls, vocab: Vocabulary, length: int) -> EncoderPlan:
        """The plan of ``vocab`` at ``length`` frames (built on first use, kept while ``vocab`` lives)."""
        key = (id(vocab), length)
        plan = _PLANS.get(key)
        if plan is None:
            plan = _PLANS[key] = cls.build(vocab, length)
            weakref.finalize(vocab, _PLANS.pop, key, None)
        return plan

    @classmethod
    def build(cls, vocab: Vocabulary, length: int) -> EncoderPlan:
        """Build the plan of ``vocab`` at ``length`` frames."""
        if length < 1:
            raise ValueError(f"length must be >= 1, got {length}")
        subs = vocab.substructures
        # One layout over the bones of every substructure: their features side by side.
        layout = FeatureLayout(
            vocab.channels, subs[0].layout.convention, tuple(b for s in subs for b in s.layout.bones)
        )
        sizes = [s.layout.size for s in subs]
        dims = [s.pca_components.shape[1] for s in subs]
        feature_slices, point_slices = _slices(sizes), _slices(dims)
        n_feat, n_dim = sum(sizes), sum(dims)
        spec = vocab.descriptor
        ns = spec.n_samples
        traj = np.zeros((ns, n_feat, n_dim))
        spread = np.zeros((n_feat, n_dim))
        bias = np.zeros(n_dim)
        for s, fs, ps in zip(subs, feature_slices, point_slices, strict=True):
            c = s.pca_components
            size = fs.stop - fs.start
            traj[:, fs, ps] = c[: ns * size].reshape(ns, size, -1) / np.sqrt(ns)
            spread[fs, ps] = spec.spread_weight * c[ns * size :]
            bias[ps] = s.pca_mean @ c
        return cls(
            layout,
            feature_slices,
            point_slices,
            resample_matrix(length, ns),
            traj.reshape(ns * n_feat, n_dim),
            spread,
            bias,
        )


_PLANS: dict[tuple[int, int], EncoderPlan] = {}


class WindowEncoder:
    """Reduced descriptors, per substructure, of the window of ``length`` frames ending at the newest.

    Parameters
    ----------
    vocab : Vocabulary
    length : int, optional
        Window length in frames; default the vocabulary's ``window_frames``.
    """

    def __init__(self, vocab: Vocabulary, length: int | None = None) -> None:
        self.vocab = vocab
        self.length = int(length if length is not None else vocab.manifest.window_frames)
        plan = EncoderPlan.of(vocab, self.length)  # refuses a length below 1
        self.layout = plan.layout
        self._feature_slices, self._point_slices = plan.feature_slices, plan.point_slices
        self._resampling, self._traj, self._spread, self._bias = plan.resampling, plan.traj, plan.spread, plan.bias
        # Each frame is written twice, L rows apart, so the last L frames are always one slice.
        self._buffer = np.zeros((2 * self.length, plan.spread.shape[0]))
        self._count = 0

    @property
    def frames(self) -> int:
        """Frames pushed since the last reset."""
        return self._count

    def reset(self) -> None:
        """Forget the stream so far."""
        self._count = 0

    def push(self, frame: np.ndarray) -> None:
        """Add one frame (n_channels,) of joint angles (already validated)."""
        row = self.layout.transform(frame[None, :])[0]
        at = self._count % self.length
        self._buffer[at] = row
        self._buffer[at + self.length] = row
        self._count += 1

    def window(self) -> np.ndarray:
        """Features of the current window (min(frames, length), n_features), oldest first."""
        if self._count == 0:
            raise ValueError("no frame pushed yet")
        if self._count < self.length:
            return self._buffer[: self._count]
        start = self._count % self.length
        return self._buffer[start : start + self.length]

    def points(self) -> list[np.ndarray]:
        """The current window's reduced descriptor, one (1, p_s) array per substructure."""
        x = self.window()
        if x.shape[0] < self.length:
            feats = [x[:, fs] for fs in self._feature_slices]
            return self.vocab.window_points(feats, np.array([x.shape[0] - 1]), self.length)
        reduced = (self._resampling @ x).reshape(-1) @ self._traj + x.std(axis=0) @ self._spread - self._bias
        return [reduced[None, ps] for ps in self._point_slices]


def _slices(sizes: list[int]) -> list[slice]:
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
