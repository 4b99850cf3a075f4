"""The typed array parts of a vocabulary: substructures, training points, stream reference, behaviors."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from primitives.isomap.projection import Projector, StackedProjector
from primitives.represent.pose import FrameLayout
from primitives.synthesis.behavior import BehaviorPrimitive
from primitives.vocab.manifest import BehaviorStage

__all__ = ["BehaviorModel", "StreamReference", "SubstructureModel", "TrainingPoints", "share_geodesics"]


@dataclass(frozen=True)
class SubstructureModel:
    """One kinematic substructure: features, descriptor reduction and its embedding.

    Attributes
    ----------
    name : str
    layout : FeatureLayout or PoseLayout
        Joint angles to per-frame features.
    pca_mean, pca_components : ndarray
        Descriptor reduction ``(d - mean) @ components``.
    projector : Projector
        Out-of-sample projection into the embedding.
    embedding : ndarray of shape (n_points, n_components)
        Training embedding (unscaled).
    scale : float
        Embedding divisor that gives every substructure equal weight at body level.
    graph : csr_matrix of shape (n_points, n_points)
        The ST-Isomap neighbourhood graph (edge lengths), for plots of the data-pair weights.
    """

    name: str
    layout: FrameLayout
    pca_mean: np.ndarray
    pca_components: np.ndarray
    projector: Projector
    embedding: np.ndarray
    scale: float
    graph: sp.csr_matrix

    def reduce(self, descriptors: np.ndarray) -> np.ndarray:
        """Descriptors (m, n_desc) to the reduced space the neighbourhoods live in."""
        return (descriptors - self.pca_mean) @ self.pca_components


@dataclass(frozen=True)
class TrainingPoints:
    """The training points (segments or windows) in performance order.

    Attributes
    ----------
    segments : ndarray of shape (n_points, 3) of int
        Each point's (motion, start, stop) frame range.
    sequence : ndarray of shape (n_points,) of int
        Sequence id: consecutive points share one while they follow each other in a motion.
    units : ndarray of shape (n_points,) of int
        Action unit of each point.
    labels : ndarray of shape (n_points,) of int
        Index into the manifest's ``labels``, ``-1`` when unlabeled.
    """

    segments: np.ndarray
    sequence: np.ndarray
    units: np.ndarray
    labels: np.ndarray

    def __post_init__(self) -> None:
        n = self.segments.shape[0]
        if self.segments.shape != (n, 3):
            raise ValueError(f"segments has shape {self.segments.shape}, expected (n_points, 3)")
        for name in ("sequence", "units", "labels"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected ({n},)")


@dataclass(frozen=True)
class StreamReference:
    """Windows cut from a vocabulary of whole segments, as a live sliding window is cut.

    Attributes
    ----------
    points : ndarray of shape (m, n_reduced)
        Reduced descriptors of every substructure, side by side.
    units : ndarray of shape (m,) of int
        The unit of the segment each window's last frame lies in.
    """

    points: np.ndarray
    units: np.ndarray

    def __post_init__(self) -> None:
        if self.points.ndim != 2 or self.units.shape != (self.points.shape[0],):
            raise ValueError(f"stream points {self.points.shape} and units {self.units.shape} do not match")


@dataclass(frozen=True)
class BehaviorModel:
    """The behavior stage's result.

    Attributes
    ----------
    units : ndarray of shape (n_points,) of int
        Behavior unit of each training point.
    embedding : ndarray of shape (n_points, d)
        The last of the further embeddings.
    primitives : list of BehaviorPrimitive
        One per behavior unit (``coherent`` tells the real behaviors).
    history : list of BehaviorStage
        Groups per further embedding.
    """

    units: np.ndarray
    embedding: np.ndarray
    primitives: list[BehaviorPrimitive]
    history: list[BehaviorStage]


def share_geodesics(
    substructures: list[SubstructureModel],
) -> tuple[list[SubstructureModel], StackedProjector | None]:
    """Stack the substructures' projectors when they are alike, and give each a view of the stack.

    The geodesics are the largest arrays of a vocabulary; the stacked projector (one call for all
    substructures, the live path) and each substructure's own projector then hold them once.
    """
    stacked = StackedProjector.stack([s.projector for s in substructures])
    if stacked is None:
        return substructures, None
    shared = [
        replace(s, projector=replace(s.projector, geodesic=stacked.geodesic[i])) for i, s in enumerate(substructures)
    ]
    return shared, stacked
