"""A trained vocabulary in memory: substructure models, training points, units.

:class:`Vocabulary` is what :func:`primitives.training.trainer.train` returns, what the vocabulary file
stores (:meth:`Vocabulary.save`, :meth:`Vocabulary.load`) and what the online recognizer uses.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from primitives.isomap.projection import Projector, StackedProjector
from primitives.represent.descriptors import DescriptorSpec, window_descriptors
from primitives.represent.features import FeatureLayout
from primitives.synthesis.action import ActionPrimitive
from primitives.synthesis.behavior import BehaviorPrimitive
from primitives.vocab.file import Manifest, load_arrays, save_arrays

__all__ = ["UNKNOWN", "SubstructureModel", "Vocabulary", "base_label"]

#: The label reported for motion far from every action unit.
UNKNOWN = "unknown"


def base_label(unit_name: str) -> str:
    """The label a unit name stands for: units sharing a majority label are "Jog", "Jog#2", ..."""
    return unit_name.split("#", 1)[0]


@dataclass
class SubstructureModel:
    """One kinematic substructure: features, descriptor reduction and its embedding.

    Attributes
    ----------
    name : str
    layout : FeatureLayout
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
    layout: FeatureLayout
    pca_mean: np.ndarray
    pca_components: np.ndarray
    projector: Projector
    embedding: np.ndarray
    scale: float
    graph: sp.csr_matrix

    def reduce(self, descriptors: np.ndarray) -> np.ndarray:
        """Descriptors (m, n_desc) to the reduced space the neighbourhoods live in."""
        return (descriptors - self.pca_mean) @ self.pca_components


@dataclass
class Vocabulary:
    """A derived motion vocabulary.

    Attributes
    ----------
    manifest : Manifest
    substructures : list of SubstructureModel
    segments : ndarray of shape (n_points, 3) of int
        Training points as (motion, start, stop) frame ranges.
    sequence : ndarray of shape (n_points,) of int
    units : ndarray of shape (n_points,) of int
        Action unit of each training point.
    point_labels : ndarray of shape (n_points,) of int
        Index into ``manifest.labels``, ``-1`` when unlabeled.
    extra_arrays : dict
        Arrays that later stages (primitives, behaviors) add.
    """

    manifest: Manifest
    substructures: list[SubstructureModel]
    segments: np.ndarray
    sequence: np.ndarray
    units: np.ndarray
    point_labels: np.ndarray
    extra_arrays: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.body_train = np.hstack([s.projector.train for s in self.substructures])
        self.body_sq = np.einsum("ij,ij->i", self.body_train, self.body_train)
        self._scales = np.array([s.scale for s in self.substructures])
        self._stacked = StackedProjector.stack([s.projector for s in self.substructures])
        if self._stacked is not None:
            # The substructures keep views into the stack: the geodesics are held once.
            for i, sub in enumerate(self.substructures):
                sub.projector = replace(sub.projector, geodesic=self._stacked.geodesic[i])

    @property
    def descriptor(self) -> DescriptorSpec:
        """How segments become vectors."""
        return DescriptorSpec(self.manifest.descriptor_samples, self.manifest.descriptor_spread)

    @property
    def primitives(self) -> dict[int, ActionPrimitive]:
        """The parameterized action primitive of every unit, by unit id."""
        if not hasattr(self, "_primitives"):
            self._primitives = {
                u.id: ActionPrimitive.from_arrays(
                    u.id, u.name, self.manifest.fps, self.extra_arrays, f"primitive/{u.id}"
                )
                for u in self.manifest.units
                if f"primitive/{u.id}/instances" in self.extra_arrays
            }
        return self._primitives

    @property
    def behaviors(self) -> list[BehaviorPrimitive]:
        """Behavior primitives (all groups; ``coherent`` tells the real behaviors)."""
        if not hasattr(self, "_behaviors"):
            self._behaviors = [BehaviorPrimitive.from_manifest(b) for b in self.manifest.extra.get("behaviors", [])]
        return list(self._behaviors)

    @property
    def max_step(self) -> float:
        """Largest frame-to-frame joint change seen in training, degrees."""
        return float(self.manifest.extra.get("max_step_degrees", 10.0))

    @property
    def unit_names(self) -> list[str]:
        """Name of each unit, by id."""
        return [u.name for u in self.manifest.units]

    @property
    def n_units(self) -> int:
        """Number of action units."""
        return len(self.manifest.units)

    @property
    def channels(self) -> tuple[str, ...]:
        """The channel layout frames must have."""
        return tuple(self.manifest.channels)

    def reference(self, stream: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Points to recognize against: (body points, their squared norms, units, unknown distance).

        ``stream=True`` gives the stream reference windows when the vocabulary has them (a
        vocabulary of whole segments does), else the training points.
        """
        if stream and "stream/points" in self.extra_arrays:
            if not hasattr(self, "_stream_sq"):
                points = self.extra_arrays["stream/points"]
                self._stream_sq = np.einsum("ij,ij->i", points, points)
            return (
                self.extra_arrays["stream/points"],
                self._stream_sq,
                self.extra_arrays["stream/units"],
                float(self.manifest.extra["stream_unknown_distance"]),
            )
        return self.body_train, self.body_sq, self.units, self.manifest.unknown_distance

    def project(self, reduced: list[np.ndarray]) -> np.ndarray:
        """Out-of-sample projection at body level, (m, n_substructures * n_components).

        ``reduced`` holds one (m, p_s) array of reduced descriptors per substructure; each
        substructure's projection is divided by its scale, as in :meth:`body_embedding`.
        """
        if self._stacked is None:
            return np.hstack(
                [s.projector.project(r)[0] / s.scale for s, r in zip(self.substructures, reduced, strict=True)]
            )
        y = self._stacked.project(np.hstack(reduced)) / self._scales[None, :, None]
        return y.reshape(y.shape[0], -1)

    def body_embedding(self) -> np.ndarray:
        """Training points at body level: each substructure's embedding over its scale, concatenated."""
        return np.hstack([s.embedding / s.scale for s in self.substructures])

    def frame_features(self, values: np.ndarray) -> list[np.ndarray]:
        """Per-substructure features of joint-angle frames (n_frames, n_channels)."""
        return [s.layout.transform(values) for s in self.substructures]

    def window_points(self, features: list[np.ndarray], ends: np.ndarray, length: int) -> list[np.ndarray]:
        """Reduced descriptors, per substructure, of the windows ending at ``ends``."""
        spec = self.descriptor
        return [
            s.reduce(window_descriptors(f, ends, length, spec))
            for s, f in zip(self.substructures, features, strict=True)
        ]

    # -- file -----------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """All arrays of the vocabulary file."""
        arrays: dict[str, np.ndarray] = {
            "points/segments": self.segments.astype(np.int64),
            "points/sequence": self.sequence.astype(np.int64),
            "points/units": self.units.astype(np.int64),
            "points/labels": self.point_labels.astype(np.int64),
        }
        for s in self.substructures:
            p = s.projector
            arrays.update(
                {
                    f"{s.name}/pca_mean": s.pca_mean,
                    f"{s.name}/pca_components": s.pca_components,
                    f"{s.name}/train": p.train,
                    f"{s.name}/geodesic": p.geodesic,
                    f"{s.name}/pinv": p.pinv,
                    f"{s.name}/mu": p.mu,
                    f"{s.name}/centre": p.centre,
                    f"{s.name}/embedding": s.embedding,
                    f"{s.name}/graph_indptr": s.graph.indptr.astype(np.int64),
                    f"{s.name}/graph_indices": s.graph.indices.astype(np.int64),
                    f"{s.name}/graph_data": s.graph.data.astype(np.float64),
                }
            )
        arrays.update(self.extra_arrays)
        return arrays

    def save(self, path: str | Path) -> Path:
        """Write the vocabulary file."""
        return save_arrays(path, self.manifest, self.to_arrays())

    @classmethod
    def load(cls, path: str | Path) -> Vocabulary:
        """Read and verify a vocabulary file (see :mod:`primitives.vocab.file`)."""
        from primitives.errors import VocabularyError

        manifest, arrays = load_arrays(path)
        try:
            return cls.from_arrays(manifest, arrays)
        except (KeyError, ValueError) as error:
            raise VocabularyError(path, f"inconsistent vocabulary file ({error})") from None

    @classmethod
    def from_arrays(cls, manifest: Manifest, arrays: dict[str, np.ndarray]) -> Vocabulary:
        """Rebuild a vocabulary from its manifest and arrays."""
        subs = []
        channels = tuple(manifest.channels)
        for entry in manifest.substructures:
            a = {k.split("/", 1)[1]: v for k, v in arrays.items() if k.startswith(entry.name + "/")}
            train = a["train"].astype(np.float64)
            projector = Projector(
                train=train,
                train_sq=np.einsum("ij,ij->i", train, train),
                geodesic=a["geodesic"],
                pinv=a["pinv"],
                mu=a["mu"],
                centre=a["centre"],
                n_neighbors=entry.n_neighbors,
            )
            layout = FeatureLayout.from_channels(channels, tuple(entry.bones), manifest.euler)
            if a["pca_components"].shape != (layout.size * (manifest.descriptor_samples + 1), entry.pca_components):
                raise ValueError(f"{entry.name}/pca_components has shape {a['pca_components'].shape}")
            n = manifest.n_points
            graph = sp.csr_matrix((a["graph_data"], a["graph_indices"], a["graph_indptr"]), shape=(n, n))
            subs.append(
                SubstructureModel(
                    entry.name,
                    layout,
                    a["pca_mean"],
                    a["pca_components"],
                    projector,
                    a["embedding"],
                    entry.scale,
                    graph,
                )
            )
        known = {
            k
            for k in arrays
            if k.startswith("points/") or k.split("/", 1)[0] in {e.name for e in manifest.substructures}
        }
        n = manifest.n_points
        segments = arrays["points/segments"]
        if segments.shape != (n, 3):
            raise ValueError(f"points/segments has shape {segments.shape}, expected ({n}, 3)")
        return cls(
            manifest=manifest,
            substructures=subs,
            segments=segments,
            sequence=arrays["points/sequence"],
            units=arrays["points/units"],
            point_labels=arrays["points/labels"],
            extra_arrays={k: v for k, v in arrays.items() if k not in known},
        )
