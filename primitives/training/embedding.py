"""Training stage 3: describe every point per substructure, reduce by PCA, embed with ST-Isomap."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from primitives.isomap import STIsomap
from primitives.isomap.graph import DisconnectedGraphWarning
from primitives.represent.descriptors import DescriptorSpec, segment_descriptor, window_descriptors
from primitives.represent.pca import fit_pca
from primitives.segment.spans import Segment
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress
from primitives.training.representation import Representation
from primitives.training.segmentation import Segmentation
from primitives.vocab.manifest import SubstructureEntry
from primitives.vocab.parts import SubstructureModel

__all__ = ["Embedding", "embed"]


@dataclass(frozen=True)
class Embedding:
    """Every substructure's embedding of the training points.

    Attributes
    ----------
    spec : DescriptorSpec
    models : list of SubstructureModel
    entries : list of SubstructureEntry
        Their summaries for the manifest.
    body : ndarray of shape (n_points, n_substructures * n_components)
        Body level: each substructure's embedding over its scale, side by side.
    """

    spec: DescriptorSpec
    models: list[SubstructureModel]
    entries: list[SubstructureEntry]
    body: np.ndarray


def embed(rep: Representation, seg: Segmentation, config: TrainerConfig, report: Progress) -> Embedding:
    """ST-Isomap of each substructure's reduced descriptors (the paper's first embedding)."""
    spec = DescriptorSpec(config.descriptor_samples, config.descriptor_spread, config.descriptor_velocity)
    n = len(seg.segments)
    models, entries = [], []
    for k, (sub, layout) in enumerate(zip(rep.substructures, rep.layouts, strict=True)):
        report(f"embed {sub.name}", k / len(rep.substructures))
        desc = _descriptors(seg.segments, rep.features, k, spec, seg.mode, seg.length)
        mean, comps = fit_pca(desc, config.pca_components, config.pca_variance)
        iso = STIsomap(
            n_components=min(config.n_components, n - 2),
            n_neighbors=min(config.n_neighbors, n - 1),
            nontrivial_window=seg.nontrivial_window,
            c_ctn=config.c_ctn,
            c_atn=seg.c_atn,
            phase_velocity_weight=config.phase_velocity_weight,
            n_landmarks=config.n_landmarks if config.n_landmarks and config.n_landmarks < n else None,
            n_projection_landmarks=config.n_projection_landmarks,
            random_state=config.seed,
            n_jobs=-1,  # large fits share Dijkstra among the cores; the same embedding
        )
        with warnings.catch_warnings():
            # Reported in the manifest (graph "components") instead of as a warning.
            warnings.simplefilter("ignore", DisconnectedGraphWarning)
            iso.fit((desc - mean) @ comps, sequence=seg.sequence)
        scale = float(np.sqrt(max(np.sum(np.maximum(iso.eigenvalues_, 0.0)), 1e-12)))
        models.append(
            SubstructureModel(sub.name, layout, mean, comps, iso.projector_, iso.embedding_, scale, iso.graph_)
        )
        entries.append(
            SubstructureEntry(
                name=sub.name,
                bones=list(sub.bones),
                pca_components=int(comps.shape[1]),
                n_components=iso.n_components,
                n_neighbors=iso.n_neighbors,
                eigenvalues=[float(v) for v in iso.eigenvalues_],
                scale=scale,
                graph={key: int(v) for key, v in iso.graph_counts_.items()},
            )
        )
    body = np.hstack([m.embedding / m.scale for m in models])
    return Embedding(spec, models, entries, body)


def _descriptors(
    segments: list[Segment], feats: list[list[np.ndarray]], sub: int, spec: DescriptorSpec, mode: str, length: int
) -> np.ndarray:
    if mode == "windows":
        by_motion: dict[int, list[int]] = {}
        for i, s in enumerate(segments):
            by_motion.setdefault(s.motion, []).append(i)
        out = np.empty((len(segments), spec.size(feats[0][sub].shape[1])))
        for motion, idx in by_motion.items():
            ends = np.array([segments[i].stop - 1 for i in idx])
            out[idx] = window_descriptors(feats[motion][sub], ends, length, spec)
        return out
    return np.array([segment_descriptor(feats[s.motion][sub][s.start : s.stop], spec) for s in segments])
