"""Fixed-length descriptors of motion segments and sliding windows.

A segment of per-frame features ``F`` (n_frames, n_features) becomes

    [ resample(F, n_samples) / sqrt(n_samples),  spread_weight * std(F, axis=0),
      velocity_weight * diff(resample(F, n_samples)) / sqrt(n_samples - 1) ]

The first part is the time-normalized trajectory (so its squared distance is the mean squared
frame distance); the second says how much each feature moves over the segment, whatever the
phase. Linear time normalization misaligns actions whose timing differs between performers (a
kick held longer, a step started later); the spread part does not depend on timing. On HDM05,
leave-one-actor-out cross-validation over the training actors chose ``spread_weight = 8`` (mean
accuracy 0.60 without the spread part, 0.86 with it), and the default follows it. The third
part, present when ``velocity_weight > 0`` (default 0: absent), is the change from each sample
to the next: how fast the features move along the trajectory, weighted apart from where they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from primitives.segment.resampling import resample

__all__ = ["DescriptorSpec", "segment_descriptor", "window_descriptors"]


@dataclass(frozen=True)
class DescriptorSpec:
    """How segments become vectors.

    Parameters
    ----------
    n_samples : int, default=8
        Frames of the time-normalized trajectory.
    spread_weight : float, default=8.0
        Weight of the per-feature standard deviation.
    velocity_weight : float, default=0.0
        Weight of the differences between consecutive samples (0: the part is left out).
    """

    n_samples: int = 8
    spread_weight: float = 8.0
    velocity_weight: float = 0.0

    def __post_init__(self) -> None:
        if self.n_samples < 2:
            raise ValueError(f"n_samples must be >= 2, got {self.n_samples}")
        if self.spread_weight < 0:
            raise ValueError(f"spread_weight must be >= 0, got {self.spread_weight}")
        if self.velocity_weight < 0:
            raise ValueError(f"velocity_weight must be >= 0, got {self.velocity_weight}")

    def size(self, n_features: int) -> int:
        """Descriptor length for ``n_features`` per frame."""
        return (self.n_samples + 1 + (self.n_samples - 1 if self.velocity_weight > 0 else 0)) * n_features

    def velocity(self, samples: np.ndarray) -> np.ndarray:
        """The velocity part of samples (m, n_samples, n_features): (m, (n_samples - 1) * n_features)."""
        steps = np.diff(samples, axis=1) * (self.velocity_weight / np.sqrt(self.n_samples - 1))
        return steps.reshape(samples.shape[0], -1)


def segment_descriptor(features: np.ndarray, spec: DescriptorSpec) -> np.ndarray:
    """The descriptor of one segment, shape (``spec.size(n_features)``,)."""
    if features.ndim != 2 or features.shape[0] < 1:
        raise ValueError(f"features must be (n_frames >= 1, n_features), got {features.shape}")
    samples = resample(features, spec.n_samples)
    parts = [samples.ravel() / np.sqrt(spec.n_samples), spec.spread_weight * features.std(axis=0)]
    if spec.velocity_weight > 0:
        parts.append(spec.velocity(samples[None])[0])
    return np.concatenate(parts)


def window_descriptors(features: np.ndarray, ends: np.ndarray, length: int, spec: DescriptorSpec) -> np.ndarray:
    """Descriptors of the windows of ``length`` frames ending at each frame in ``ends``.

    Windows are clipped at the first frame (a window ending at frame 3 covers frames 0..3).
    The spread uses running sums, so the cost does not grow with ``length``.

    Returns
    -------
    ndarray of shape (len(ends), ``spec.size(n_features)``)
    """
    ends = np.asarray(ends, dtype=np.int64)
    if features.ndim != 2:
        raise ValueError(f"features must be 2-D, got shape {features.shape}")
    if length < 1:
        raise ValueError(f"length must be >= 1, got {length}")
    if ends.size and (ends.min() < 0 or ends.max() >= features.shape[0]):
        raise ValueError(f"ends must lie in [0, {features.shape[0]}), got {ends.min()}..{ends.max()}")
    starts = np.maximum(ends - length + 1, 0)
    span = (ends - starts).astype(np.float64)
    # Sample positions (linear resampling of the window's frames).
    pos = starts[:, None] + span[:, None] * np.linspace(0.0, 1.0, spec.n_samples)[None, :]
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, features.shape[0] - 1)
    frac = (pos - lo)[..., None]
    samples = features[lo] * (1.0 - frac) + features[hi] * frac
    traj = samples.reshape(len(ends), -1) / np.sqrt(spec.n_samples)
    csum = np.vstack([np.zeros((1, features.shape[1])), np.cumsum(features, axis=0)])
    csq = np.vstack([np.zeros((1, features.shape[1])), np.cumsum(features * features, axis=0)])
    count = (ends - starts + 1).astype(np.float64)[:, None]
    mean = (csum[ends + 1] - csum[starts]) / count
    var = np.maximum((csq[ends + 1] - csq[starts]) / count - mean * mean, 0.0)
    parts = [traj, spec.spread_weight * np.sqrt(var)]
    if spec.velocity_weight > 0:
        parts.append(spec.velocity(samples))
    return np.hstack(parts)
