"""The one mapping between a vocabulary's typed parts and the flat, named arrays of its file.

Every array name of the file format is spelled here and nowhere else:

| name | part |
| --- | --- |
| ``points/segments``, ``points/sequence``, ``points/units``, ``points/labels`` | :class:`TrainingPoints` |
| ``<substructure>/`` + each of ``_SUBSTRUCTURE_ARRAYS`` | :class:`SubstructureModel` |
| ``primitive/<unit>/instances``, ``durations``, ``params``, ``param_mean``, ``param_axes`` | :class:`ActionPrimitive` |
| ``behaviors/units``, ``behaviors/embedding`` | :class:`BehaviorModel` (its primitives are in the manifest) |
| ``stream/points``, ``stream/units`` | :class:`StreamReference` |
| ``novelty/`` + any of the above | the novelty source's parts (``Manifest.novelty_source``) |
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from primitives.isomap.projection import Projector
from primitives.represent.descriptors import DescriptorSpec
from primitives.represent.pose import frame_layouts
from primitives.synthesis.action import ActionPrimitive
from primitives.synthesis.behavior import BehaviorPrimitive
from primitives.vocab.manifest import BehaviorEntry, Manifest
from primitives.vocab.parts import BehaviorModel, StreamReference, SubstructureModel, TrainingPoints

__all__ = ["NOVELTY_PREFIX", "Parts", "behavior_entry", "flatten", "unflatten"]

#: The prefix of a novelty source's arrays (the vocabulary whose novelty decides ``unknown``).
NOVELTY_PREFIX = "novelty/"


@dataclass(frozen=True)
class Parts:
    """Everything of a vocabulary that is arrays, typed."""

    substructures: list[SubstructureModel]
    points: TrainingPoints
    primitives: dict[int, ActionPrimitive]
    behavior: BehaviorModel | None
    stream: StreamReference | None


def behavior_entry(behavior: BehaviorPrimitive, names: list[str]) -> BehaviorEntry:
    """The manifest entry of a behavior primitive (``names``: unit names by id)."""
    return BehaviorEntry(
        id=behavior.id,
        name=" > ".join(names[a] for a in behavior.actions),
        actions=list(behavior.actions),
        action_names=[names[a] for a in behavior.actions],
        transitions=behavior.transitions.astype(int).tolist(),
        runs=behavior.runs,
        size=behavior.size,
        coherent=behavior.coherent,
    )


def _behavior(entry: BehaviorEntry) -> BehaviorPrimitive:
    k = len(entry.actions)
    transitions = np.array(entry.transitions, dtype=np.float64)
    if transitions.shape != (k, k):
        raise ValueError(f"behavior {entry.id} has transitions of shape {transitions.shape}, expected ({k}, {k})")
    return BehaviorPrimitive(entry.id, list(entry.actions), transitions, entry.runs, entry.size, entry.coherent)


def flatten(parts: Parts) -> dict[str, np.ndarray]:
    """The named arrays of the file."""
    p = parts.points
    arrays: dict[str, np.ndarray] = {
        "points/segments": p.segments.astype(np.int64),
        "points/sequence": p.sequence.astype(np.int64),
        "points/units": p.units.astype(np.int64),
        "points/labels": p.labels.astype(np.int64),
    }
    for s in parts.substructures:
        q = s.projector
        arrays.update(
            {
                f"{s.name}/pca_mean": s.pca_mean,
                f"{s.name}/pca_components": s.pca_components,
                f"{s.name}/train": q.train,
                f"{s.name}/geodesic": q.geodesic,
                f"{s.name}/pinv": q.pinv,
                f"{s.name}/mu": q.mu,
                f"{s.name}/centre": q.centre,
                f"{s.name}/embedding": s.embedding,
                f"{s.name}/graph_indptr": s.graph.indptr.astype(np.int64),
                f"{s.name}/graph_indices": s.graph.indices.astype(np.int64),
                f"{s.name}/graph_data": s.graph.data.astype(np.float64),
            }
        )
    for unit, a in parts.primitives.items():
        arrays.update(
            {
                f"primitive/{unit}/instances": a.instances.astype(np.float32),
                f"primitive/{unit}/durations": a.durations,
                f"primitive/{unit}/params": a.params,
                f"primitive/{unit}/param_mean": a.param_mean,
                f"primitive/{unit}/param_axes": a.param_axes,
            }
        )
    if parts.behavior is not None:
        arrays["behaviors/units"] = parts.behavior.units.astype(np.int64)
        arrays["behaviors/embedding"] = parts.behavior.embedding
    if parts.stream is not None:
        arrays["stream/points"] = parts.stream.points
        arrays["stream/units"] = parts.stream.units.astype(np.int64)
    return arrays


def _substructure(manifest: Manifest, index: int, arrays: dict[str, np.ndarray]) -> SubstructureModel:
    entry = manifest.substructures[index]
    a = {name: arrays[f"{entry.name}/{name}"] for name in _SUBSTRUCTURE_ARRAYS}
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
    tree = manifest.skeleton.tree() if manifest.skeleton is not None else None
    (layout,) = frame_layouts(tuple(manifest.channels), [entry.bones], manifest.euler, manifest.training.features, tree)
    spec = DescriptorSpec(manifest.descriptor_samples, manifest.descriptor_spread, manifest.descriptor_velocity)
    if a["pca_components"].shape != (spec.size(layout.size), entry.pca_components):
        raise ValueError(f"{entry.name}/pca_components has shape {a['pca_components'].shape}")
    n = manifest.n_points
    graph = sp.csr_matrix((a["graph_data"], a["graph_indices"], a["graph_indptr"]), shape=(n, n))
    return SubstructureModel(
        entry.name, layout, a["pca_mean"], a["pca_components"], projector, a["embedding"], entry.scale, graph
    )


_SUBSTRUCTURE_ARRAYS = (
    "pca_mean",
    "pca_components",
    "train",
    "geodesic",
    "pinv",
    "mu",
    "centre",
    "embedding",
    "graph_indptr",
    "graph_indices",
    "graph_data",
)


def unflatten(manifest: Manifest, arrays: dict[str, np.ndarray]) -> Parts:
    """The typed parts of a file's arrays.

    Raises
    ------
    KeyError, ValueError
        An array is missing or has the wrong shape.
    """
    substructures = [_substructure(manifest, i, arrays) for i in range(len(manifest.substructures))]
    points = TrainingPoints(
        arrays["points/segments"], arrays["points/sequence"], arrays["points/units"], arrays["points/labels"]
    )
    if points.segments.shape[0] != manifest.n_points:
        raise ValueError(f"points/segments has {points.segments.shape[0]} rows, expected {manifest.n_points}")
    primitives = {
        u.id: ActionPrimitive(
            u.id,
            u.name,
            arrays[f"primitive/{u.id}/instances"].astype(np.float64),
            arrays[f"primitive/{u.id}/durations"],
            arrays[f"primitive/{u.id}/params"],
            arrays[f"primitive/{u.id}/param_mean"],
            arrays[f"primitive/{u.id}/param_axes"],
            manifest.fps,
        )
        for u in manifest.units
        if f"primitive/{u.id}/instances" in arrays
    }
    behavior = None
    if "behaviors/units" in arrays:
        behavior = BehaviorModel(
            arrays["behaviors/units"],
            arrays["behaviors/embedding"],
            [_behavior(b) for b in manifest.behaviors],
            list(manifest.behavior_history),
        )
    stream = StreamReference(arrays["stream/points"], arrays["stream/units"]) if "stream/points" in arrays else None
    return Parts(substructures, points, primitives, behavior, stream)
