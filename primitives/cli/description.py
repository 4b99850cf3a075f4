"""What ``primitives inspect`` says of a vocabulary: a typed, JSON-able summary (``--json``).

The keys are the inspect contract: :class:`Description` and the summaries inside it name
every one. The manifest's own records (clustering, recognizer settings, behaviors) appear as
their pydantic models dump them.
"""

from typing import Any, TypedDict

from primitives.synthesis.action import ActionPrimitive
from primitives.vocab.manifest import Manifest
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["Description", "PrimitiveSummary", "SubstructureSummary", "UnitSummary", "describe"]


class SubstructureSummary(TypedDict):
    """One kinematic substructure: its bones, PCA dimensions, graph and leading eigenvalues."""

    name: str
    bones: list[str]
    pca: int
    graph: dict[str, int]
    eigenvalues: list[float]


class UnitSummary(TypedDict):
    """One action unit: its id, name (majority label), size and purity (None without labels)."""

    id: int
    name: str
    size: int
    purity: float | None


class PrimitiveSummary(TypedDict):
    """One action primitive: its instances, parameters, duration range and condition radii."""

    unit: int
    name: str
    instances: int
    params: int
    duration_s: list[float]
    pre_radius_deg: float
    post_radius_deg: float


class Description(TypedDict):
    """``primitives inspect --json``: a vocabulary in one object."""

    format_version: int
    created: str
    fps: float
    channels: int
    segmentation: str
    features: str
    features_reason: str
    novelty: str
    novelty_reason: str
    novelty_features: str
    unknown_calibration: str
    skeleton: str
    window_frames: int | None
    points: int
    motions: list[str]
    substructures: list[SubstructureSummary]
    clustering: dict[str, Any]
    recognizer: dict[str, Any]
    units: list[UnitSummary]
    primitives: list[PrimitiveSummary]
    behaviors: list[dict[str, Any]]


def describe(vocab: Vocabulary) -> Description:
    """A JSON-able summary of a vocabulary."""
    m = vocab.manifest
    return {
        "format_version": m.format_version,
        "created": m.created,
        "fps": m.fps,
        "channels": len(m.channels),
        "segmentation": m.segmentation,
        "features": m.training.features,
        "features_reason": m.features_reason,
        "novelty": m.training.novelty,
        "novelty_reason": m.novelty_reason,
        "novelty_features": m.novelty_source.training.features if m.novelty_source is not None else m.training.features,
        "unknown_calibration": m.training.unknown_calibration,
        "skeleton": _skeleton(m),
        "window_frames": m.window_frames,
        "points": m.n_points,
        "motions": [e.name for e in m.motions],
        "substructures": [
            {
                "name": s.name,
                "bones": s.bones,
                "pca": s.pca_components,
                "graph": s.graph,
                "eigenvalues": [round(v, 4) for v in s.eigenvalues],
            }
            for s in m.substructures
        ],
        "clustering": m.clustering.model_dump(exclude_none=True),
        "recognizer": m.recognizer.model_dump(),
        "units": [{"id": u.id, "name": u.name, "size": u.size, "purity": u.purity} for u in m.units],
        "primitives": [_primitive_summary(p) for p in vocab.primitives.values()],
        "behaviors": [b.model_dump() for b in m.behaviors],
    }


def _primitive_summary(primitive: ActionPrimitive) -> PrimitiveSummary:
    _pre, pre_radius = primitive.precondition
    _post, post_radius = primitive.postcondition
    return {
        "unit": primitive.unit,
        "name": primitive.name,
        "instances": len(primitive.instances),
        "params": int(primitive.params.shape[1]),
        "duration_s": [round(float(primitive.durations.min()), 3), round(float(primitive.durations.max()), 3)],
        "pre_radius_deg": round(pre_radius, 2),
        "post_radius_deg": round(post_radius, 2),
    }


def _skeleton(m: Manifest) -> str:
    """The skeleton positions are posed on: ``"canonical"``, a BVH file's name, or ``""`` (rotations)."""
    posed = [x for x in (m, m.novelty_source) if x is not None and x.training.features == "positions"]
    if not posed:
        return ""
    return posed[0].skeleton.name if posed[0].skeleton is not None else "canonical"
