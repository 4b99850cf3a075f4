"""Training stage 1: the motions as per-frame features (rotations or positions) of each kinematic substructure."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from primitives.data.motion import Motion
from primitives.errors import TrainingDataError
from primitives.recognize.kernels import features_of
from primitives.represent.pose import FrameLayout, motion_layouts
from primitives.represent.substructures import Substructure, default_substructures, parse_substructures, resolve
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress

__all__ = ["Representation", "check_motions", "represent", "substructures_of"]


@dataclass(frozen=True)
class Representation:
    """The training motions as per-frame features of each substructure.

    Attributes
    ----------
    substructures : tuple of Substructure
    layouts : list of FeatureLayout or PoseLayout
        One per substructure.
    features : list of list of ndarray
        ``features[motion][substructure]``: (n_frames, n_features) per-frame features.
    fps : float
    """

    substructures: tuple[Substructure, ...]
    layouts: list[FrameLayout]
    features: list[list[np.ndarray]]
    fps: float


def check_motions(motions: Sequence[Motion]) -> None:
    """Refuse an empty set or motions of different layouts, frame rates or Euler conventions."""
    if not motions:
        raise TrainingDataError("motions is empty: nothing to train on")
    first = motions[0]
    for m in motions[1:]:
        if m.channels != first.channels:
            raise TrainingDataError(
                f"motion {m.name!r} has another channel layout than {first.name!r} "
                f"({len(m.channels)} vs {len(first.channels)} channels)"
            )
        if not math.isclose(m.fps, first.fps, rel_tol=1e-6):
            raise TrainingDataError(f"motion {m.name!r} has {m.fps} fps, {first.name!r} has {first.fps}")
        if m.euler != first.euler:
            raise TrainingDataError(f"motion {m.name!r} uses {m.euler} Euler angles, {first.name!r} {first.euler}")


def substructures_of(first: Motion, config: TrainerConfig) -> tuple[Substructure, ...]:
    """The kinematic substructures of ``first``'s skeleton: ``config``'s, else the skeleton's
    preset, else (a BVH file's skeleton) its torso and limbs by shape."""
    if config.substructures:
        named = parse_substructures(config.substructures)
    else:
        parents = first.skeleton.joint_parents() if first.skeleton is not None else None
        named = default_substructures(first.bones, parents)
    return tuple(resolve(named, first.bones))


def represent(motions: Sequence[Motion], config: TrainerConfig, report: Progress) -> Representation:
    """Per-frame features of every motion, per substructure (the skeleton's preset unless configured)."""
    if config.features == "auto":
        raise ValueError("features 'auto' is resolved by train() before the motions are represented")
    first = motions[0]
    substructures = substructures_of(first, config)
    layouts = motion_layouts(first, [s.bones for s in substructures], config.features)
    report("features", 0.0)
    features = []
    for i, m in enumerate(motions):
        features.append([features_of(lay, m.values) for lay in layouts])
        report("features", (i + 1) / len(motions))
    return Representation(substructures, layouts, features, first.fps)
