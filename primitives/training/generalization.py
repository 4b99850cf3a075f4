"""Training stage 6: generalize each unit into an action primitive, and find the behaviors."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from primitives.data.motion import Motion
from primitives.synthesis.action import ActionPrimitive
from primitives.synthesis.behavior import behavior_units_of, derive_behaviors
from primitives.training.config import TrainerConfig
from primitives.training.embedding import Embedding
from primitives.training.progress import Progress
from primitives.training.segmentation import Segmentation
from primitives.training.units import Units
from primitives.vocab.manifest import BehaviorStage
from primitives.vocab.parts import BehaviorModel

__all__ = ["behaviors", "max_channel_speed", "max_frame_step", "primitives"]


def primitives(
    motions: Sequence[Motion], seg: Segmentation, emb: Embedding, units: Units, config: TrainerConfig, report: Progress
) -> dict[int, ActionPrimitive]:
    """The parameterized action primitive of every unit (section 4.1), by unit id."""
    fps = motions[0].fps
    out = {}
    for entry in units.entries:
        report("primitives", entry.id / len(units.entries))
        members = np.flatnonzero(units.of_point == entry.id)
        trajectories = [
            motions[seg.segments[i].motion].values[seg.segments[i].start : seg.segments[i].stop] for i in members
        ]
        out[entry.id] = ActionPrimitive.from_segments(
            entry.id,
            entry.name,
            trajectories,
            emb.body[members],
            fps,
            config.primitive_samples,
            config.primitive_instances,
        )
    return out


def behaviors(
    seg: Segmentation, emb: Embedding, units: Units, config: TrainerConfig, report: Progress
) -> BehaviorModel | None:
    """Behavior units from the further embeddings, and their primitives (sections 5, 5.1).

    ``None`` when ``behavior_iterations`` is 0 or there are too few points (8 or fewer).
    """
    if config.behavior_iterations <= 0 or len(seg.segments) <= 8:
        return None
    report("behaviors", 0.0)
    behavior_units, last, history = behavior_units_of(
        emb.body, seg.sequence, config.behavior_iterations, share=config.behavior_join_share
    )
    found = derive_behaviors(units.of_point, seg.sequence, behavior_units)
    stages = [BehaviorStage(embedding=h["embedding"], n_groups=h["n_groups"], ari=h.get("ari")) for h in history]
    report("behaviors", 1.0)
    return BehaviorModel(behavior_units.astype(np.int64), last, found, stages)


def max_channel_speed(motions: Sequence[Motion]) -> list[float]:
    """Largest speed of each channel over the motions (degrees/s, central differences, turns unwrapped)."""
    speeds = [
        np.abs(np.gradient(np.unwrap(m.values, period=360.0, axis=0), 1.0 / m.fps, axis=0)).max(axis=0)
        for m in motions
        if m.n_frames > 2
    ]
    if not speeds:
        return [0.0] * len(motions[0].channels)
    return [round(float(v), 3) for v in np.max(speeds, axis=0)]


def max_frame_step(motions: Sequence[Motion]) -> float:
    """Largest frame-to-frame change of any joint angle in the motions (degrees, whole turns unwrapped)."""
    steps = [
        np.abs(np.diff(np.unwrap(m.values, period=360.0, axis=0), axis=0)).max() for m in motions if m.n_frames > 1
    ]
    return float(max(steps)) if steps else 1.0
