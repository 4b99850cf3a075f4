"""Parameterized action primitives: an action unit generalized by interpolation (section 4.1).

Each action unit keeps up to ``max_instances`` of its member segments as joint-angle
trajectories, time-normalized to ``n_samples`` frames (whole-turn offsets aligned to the first
instance, so that HDM05's +-3000 degree channels interpolate sensibly). The parameters of an
instance are its body-level embedding coordinates, reduced by PCA to at most three dimensions:
the unit's "adverbs" as the data define them. A new observed segment's projection gives its
parameters directly. Synthesis interpolates the instances (Shepard or radial basis) and the
durations. It clamps parameters to the instances' bounding box and reports ``clamped``.
Pre- and post-conditions are where the instances begin and end in joint space.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np

from primitives.segment.resampling import resample
from primitives.synthesis.interpolation import RBFInterpolant, fit_rbf, shepard_weights

__all__ = ["ActionPrimitive", "Interpolation", "Synthesis", "align_turns", "farthest_points"]

Method = Literal["rbf", "shepard"]


def align_turns(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Shift each channel of ``values`` (n, C) by whole turns so its mean is nearest ``reference`` (C,)."""
    turns = np.round((values.mean(axis=0) - reference) / 360.0)
    return values - 360.0 * turns


def farthest_points(x: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` rows of ``x`` spread out by farthest-point sampling (first: the medoid-ish row)."""
    n = x.shape[0]
    if k >= n:
        return np.arange(n)
    chosen = [int(np.argmin(((x - x.mean(axis=0)) ** 2).sum(axis=1)))]
    d = ((x - x[chosen[0]]) ** 2).sum(axis=1)
    while len(chosen) < k:
        nxt = int(np.argmax(d))
        chosen.append(nxt)
        d = np.minimum(d, ((x - x[nxt]) ** 2).sum(axis=1))
    return np.sort(np.array(chosen))


@dataclass(frozen=True)
class Interpolation:
    """The instances interpolated at some parameters, before resampling to a frame rate.

    Attributes
    ----------
    trajectory : ndarray of shape (n_samples, n_channels)
        Time-normalized joint angles, degrees.
    duration : float
        Interpolated duration, seconds (within the instances' range).
    params : ndarray
        The parameters used (after clamping).
    clamped : bool
        Whether the requested parameters lay outside the instances' span and were clamped.
    """

    trajectory: np.ndarray
    duration: float
    params: np.ndarray
    clamped: bool


@dataclass(frozen=True)
class Synthesis:
    """A synthesized trajectory.

    Attributes
    ----------
    frames : ndarray of shape (n_frames, n_channels)
        Joint angles, degrees.
    params : ndarray
        The parameters used (after clamping).
    clamped : bool
        Whether the requested parameters lay outside the instances' span and were clamped.
    """

    frames: np.ndarray
    params: np.ndarray
    clamped: bool


@dataclass(eq=False)
class ActionPrimitive:
    """One action unit, generalized.

    Attributes
    ----------
    unit : int
    name : str
    instances : ndarray of shape (n_instances, n_samples, n_channels)
        Time-normalized joint-angle trajectories.
    durations : ndarray of shape (n_instances,)
        Seconds.
    params : ndarray of shape (n_instances, n_params)
    param_mean : ndarray of shape (n_embedding,)
    param_axes : ndarray of shape (n_embedding, n_params)
        Body-level embedding coordinates to parameters: ``(y - mean) @ axes``.
    fps : float
    """

    unit: int
    name: str
    instances: np.ndarray
    durations: np.ndarray
    params: np.ndarray
    param_mean: np.ndarray
    param_axes: np.ndarray
    fps: float

    @cached_property
    def _flat(self) -> np.ndarray:
        # Each instance flattened, with its duration as the last value: one interpolation for both.
        return np.hstack([self.instances.reshape(len(self.instances), -1), self.durations[:, None]])

    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.params.min(axis=0), self.params.max(axis=0)

    @cached_property
    def _rbf(self) -> RBFInterpolant:
        return fit_rbf(self.params, self._flat)

    @classmethod
    def from_segments(
        cls,
        unit: int,
        name: str,
        segments: list[np.ndarray],
        embedding: np.ndarray,
        fps: float,
        n_samples: int = 32,
        max_instances: int = 24,
    ) -> ActionPrimitive:
        """Build a primitive from member segments (raw joint angles) and their body-level embeddings."""
        if len(segments) != embedding.shape[0] or not segments:
            raise ValueError(f"{len(segments)} segments but embedding has {embedding.shape[0]} rows")
        keep = farthest_points(embedding, max_instances)
        reference = segments[int(keep[0])].mean(axis=0)
        instances = np.stack([resample(align_turns(segments[i], reference), n_samples) for i in keep])
        durations = np.array([segments[i].shape[0] / fps for i in keep])
        y = embedding[keep]
        mean = y.mean(axis=0)
        q = max(1, min(3, len(keep) - 1))
        if len(keep) > 1:
            _, _, vt = np.linalg.svd(y - mean, full_matrices=False)
            axes = vt[:q].T
        else:
            axes = np.zeros((y.shape[1], 1))
        return cls(unit, name, instances, durations, (y - mean) @ axes, mean, axes, fps)

    @property
    def n_channels(self) -> int:
        """Joint-angle channels."""
        return int(self.instances.shape[2])

    @property
    def precondition(self) -> tuple[np.ndarray, float]:
        """Where instances begin: mean start pose and the largest distance of a start from it."""
        starts = self.instances[:, 0, :]
        centre = starts.mean(axis=0)
        return centre, float(np.sqrt(((starts - centre) ** 2).sum(axis=1)).max())

    @property
    def postcondition(self) -> tuple[np.ndarray, float]:
        """Where instances end: mean end pose and the largest distance of an end from it."""
        ends = self.instances[:, -1, :]
        centre = ends.mean(axis=0)
        return centre, float(np.sqrt(((ends - centre) ** 2).sum(axis=1)).max())

    def params_of(self, embedding: np.ndarray) -> np.ndarray:
        """Parameters of a body-level embedding point (e.g. a recognized window's projection)."""
        return (np.asarray(embedding) - self.param_mean) @ self.param_axes

    def params_for_start(self, pose: np.ndarray) -> np.ndarray:
        """Parameters whose synthesis starts near ``pose``: Shepard blend by start-pose distance."""
        starts = self.instances[:, 0, :]
        w = shepard_weights(np.asarray(pose, dtype=np.float64), starts, power=4.0)
        return w @ self.params

    def clamp(self, params: np.ndarray) -> tuple[np.ndarray, bool]:
        """Parameters clamped to the instances' bounding box, and whether they had to be."""
        params = np.asarray(params, dtype=np.float64).reshape(-1)
        if params.shape != (self.params.shape[1],):
            raise ValueError(
                f"params has shape {params.shape}, primitive {self.name!r} takes ({self.params.shape[1]},)"
            )
        low, high = self._bounds
        clamped = np.clip(params, low, high)
        return clamped, bool(np.any(np.abs(clamped - params) > 1e-9 * (1 + np.abs(params))))

    def interpolate(self, params: np.ndarray | None = None, method: Method = "rbf") -> Interpolation:
        """The time-normalized trajectory and the duration at ``params``.

        Parameters
        ----------
        params : ndarray of shape (n_params,), optional
            Default: the centre of the instances.
        method : {"rbf", "shepard"}
        """
        if params is None:
            params = self.params.mean(axis=0)
        p, clamped = self.clamp(params)
        if method == "shepard" or len(self.instances) < 3:
            values = shepard_weights(p, self.params) @ self._flat
        elif method == "rbf":
            values = self._rbf(p)
        else:
            raise ValueError(f"method must be 'rbf' or 'shepard', got {method!r}")
        trajectory = values[:-1].reshape(self.instances.shape[1], self.n_channels)
        duration = float(np.clip(values[-1], self.durations.min(), self.durations.max()))
        return Interpolation(trajectory, duration, p, clamped)

    def synthesize(
        self, params: np.ndarray | None = None, method: Method = "rbf", n_frames: int | None = None
    ) -> Synthesis:
        """A joint-angle trajectory of this action.

        Parameters
        ----------
        params : ndarray of shape (n_params,), optional
            Default: the centre of the instances.
        method : {"rbf", "shepard"}
        n_frames : int, optional
            Default: the interpolated duration at the primitive's frame rate.
        """
        shape = self.interpolate(params, method)
        frames = n_frames if n_frames is not None else max(2, round(shape.duration * self.fps))
        return Synthesis(resample(shape.trajectory, frames), shape.params, shape.clamped)
