"""The trainer's stages from the representation to the vocabulary, for a concrete unit derivation.

:func:`train_fixed` runs them in order; :func:`iter_candidates` shares the stages before the
units among several derivations (for ``clustering="auto"``'s candidates,
:mod:`primitives.evaluation.selection`); :func:`assemble` is the last stage. The public
:func:`~primitives.training.trainer.train` resolves ``auto`` first and then calls
:func:`train_fixed`; this module knows nothing of that choice, so the selection can train
candidates without an import cycle.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import replace
from datetime import UTC, datetime

import numpy as np

from primitives.data.motion import Motion
from primitives.kinematics.canonical import CANONICAL
from primitives.represent.pose import pose_skeleton
from primitives.segment.spans import TrainingRange
from primitives.synthesis.action import ActionPrimitive
from primitives.training import generalization
from primitives.training.calibration import Calibration, calibrate
from primitives.training.config import TrainerConfig
from primitives.training.embedding import Embedding, embed
from primitives.training.progress import Progress, silent
from primitives.training.representation import Representation, check_motions, represent
from primitives.training.segmentation import Segmentation, segment
from primitives.training.units import UNIT_SETTINGS, DerivedUnits, Units, cluster, fixed_split
from primitives.vocab.arrays import Parts, behavior_entry
from primitives.vocab.manifest import (
    FORMAT_VERSION,
    TRAINING_VERSION,
    Manifest,
    MotionEntry,
    RecognizerSettings,
    SelectionEntry,
    SkeletonEntry,
)
from primitives.vocab.parts import BehaviorModel, TrainingPoints
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["assemble", "iter_candidates", "train_candidates", "train_fixed"]


def train_fixed(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings,
    report: Progress = silent,
    selection: SelectionEntry | None = None,
) -> Vocabulary:
    """Every stage in order for a ``config`` whose unit derivation is not ``auto``.

    ``selection``: how the derivation was chosen, recorded in the vocabulary's clustering summary.
    """
    if config.clustering == "auto" and config.units == "derived":
        raise ValueError("train_fixed needs a unit derivation, not 'auto' (train() chooses one first)")
    config = fixed_split(config)
    check_motions(motions)
    rep = represent(motions, config, report)
    seg = segment(motions, ranges, config, rep)
    emb = embed(rep, seg, config, report)
    units = cluster(emb, seg, config, report)
    if selection is not None:
        units = replace(units, clustering=units.clustering.model_copy(update={"selection": selection}))
    return _after_units(motions, config, rep, seg, emb, units, recognizer, report)


def train_candidates(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    methods: Sequence[str] | Mapping[str, TrainerConfig],
    recognizer: RecognizerSettings | None = None,
) -> dict[str, Vocabulary]:
    """One vocabulary per unit derivation, from one representation, segmentation and embedding:
    the stages before the units do not depend on how the units are found.

    ``methods`` names values of ``TrainerConfig.clustering`` (but ``auto``), each trained as
    :func:`train` with ``config`` and that method; or maps names to configurations that differ
    from ``config`` only in the unit stage's settings (:data:`UNIT_SETTINGS`) and in
    ``behavior_iterations``. :func:`iter_candidates` gives them one at a time.

    Raises
    ------
    ValueError
        A method is ``auto``, or a configuration differs from ``config`` before the units.
    """
    return dict(iter_candidates(motions, ranges, config, methods, recognizer))


def iter_candidates(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    methods: Sequence[str] | Mapping[str, TrainerConfig],
    recognizer: RecognizerSettings | None = None,
) -> Iterator[tuple[str, Vocabulary]]:
    """:func:`train_candidates` one candidate at a time, so that a caller keeps only the one it scores.

    The arguments are checked before the first candidate is trained.
    """
    check_motions(motions)
    configs = (
        dict(methods)
        if isinstance(methods, Mapping)
        else {method: fixed_split(config.model_copy(update={"clustering": method})) for method in methods}
    )
    shared = set(TrainerConfig.model_fields) - UNIT_SETTINGS - {"behavior_iterations"}
    for name, each in configs.items():
        if "auto" in (each.clustering, each.label_split):
            raise ValueError(f"methods must name unit derivations, not 'auto' (candidate {name!r})")
        differ = sorted(key for key in shared if getattr(each, key) != getattr(config, key))
        if differ:
            raise ValueError(f"candidate {name!r} differs from config before the units: {differ}")
    return _iter_trained(motions, ranges, config, configs, recognizer or RecognizerSettings())


def _iter_trained(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    configs: dict[str, TrainerConfig],
    recognizer: RecognizerSettings,
) -> Iterator[tuple[str, Vocabulary]]:
    rep = represent(motions, config, silent)
    seg = segment(motions, ranges, config, rep)
    emb = embed(rep, seg, config, silent)
    memo: DerivedUnits = {}  # a candidate and its +split twin derive their units once
    for name, each in configs.items():
        units = cluster(emb, seg, each, silent, memo)
        yield name, _after_units(motions, each, rep, seg, emb, units, recognizer, silent)


def _after_units(
    motions: Sequence[Motion],
    config: TrainerConfig,
    rep: Representation,
    seg: Segmentation,
    emb: Embedding,
    units: Units,
    settings: RecognizerSettings,
    report: Progress,
) -> Vocabulary:
    """The stages from the units on: calibration, primitives, behaviors, the vocabulary."""
    calibration = calibrate(motions, rep, seg, emb, units, config)
    primitives = generalization.primitives(motions, seg, emb, units, config, report)
    behaviors = generalization.behaviors(seg, emb, units, config, report)
    return assemble(motions, config, seg, emb, units, calibration, primitives, behaviors, settings)


def assemble(
    motions: Sequence[Motion],
    config: TrainerConfig,
    seg: Segmentation,
    emb: Embedding,
    units: Units,
    calibration: Calibration,
    primitives: dict[int, ActionPrimitive],
    behaviors: BehaviorModel | None,
    recognizer: RecognizerSettings,
) -> Vocabulary:
    """The vocabulary of the stages' results: its manifest and its typed parts."""
    first = motions[0]
    names = [u.name for u in units.entries]
    manifest = Manifest(
        format_version=FORMAT_VERSION,
        created=datetime.now(UTC).isoformat(timespec="seconds"),
        # The settings as used: defaults that depend on the segmentation resolved.
        training=config.model_copy(update={"c_atn": seg.c_atn, "nontrivial_window": seg.nontrivial_window}),
        training_version=TRAINING_VERSION,
        recognizer=recognizer,
        fps=first.fps,
        channels=list(first.channels),
        euler=first.euler,
        skeleton=_skeleton_entry(first, config),
        substructures=emb.entries,
        descriptor_samples=emb.spec.n_samples,
        descriptor_spread=emb.spec.spread_weight,
        descriptor_velocity=emb.spec.velocity_weight,
        segmentation=seg.mode,
        segmentation_reason=seg.reason,
        window_frames=seg.length,
        hop_frames=seg.hop,
        motions=[MotionEntry(name=m.name, n_frames=m.n_frames) for m in motions],
        labels=units.labels,
        units=units.entries,
        unknown_distance=calibration.unknown_distance,
        stream_unknown_distance=calibration.stream_unknown_distance,
        relative_unknown=calibration.relative_unknown,
        stream_relative_unknown=calibration.stream_relative_unknown,
        n_points=len(seg.segments),
        clustering=units.clustering,
        max_step_degrees=max(generalization.max_frame_step(motions), 1e-6),
        max_speed_degrees=generalization.max_channel_speed(motions),
        behaviors=[behavior_entry(b, names) for b in behaviors.primitives] if behaviors is not None else [],
        behavior_history=behaviors.history if behaviors is not None else [],
    )
    points = TrainingPoints(
        np.array([[s.motion, s.start, s.stop] for s in seg.segments], dtype=np.int64),
        seg.sequence,
        units.of_point,
        units.point_labels,
    )
    return Vocabulary.assemble(manifest, Parts(emb.models, points, primitives, behaviors, calibration.stream))


def _skeleton_entry(first: Motion, config: TrainerConfig) -> SkeletonEntry | None:
    """The skeleton positions were posed on, where it is not the canonical one (BVH motions')."""
    if config.features != "positions":
        return None
    tree = pose_skeleton(first)
    return None if tree is CANONICAL else SkeletonEntry.of_tree(tree)
