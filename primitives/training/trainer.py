"""Deriving action units from motion: the offline method of Jenkins & Matarić (IROS 2002).

Motion segments are described per kinematic substructure, reduced by PCA, embedded with
spatio-temporal Isomap (5 dimensions each), concatenated to body level and clustered into action
units with bounding-box sweep-and-prune. Labels, when given, only name the units (the majority
label of each unit's members); they play no part in deriving them.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from primitives.data.motion import Motion
from primitives.isomap import STIsomap
from primitives.isomap.graph import DisconnectedGraphWarning, positions
from primitives.isomap.neighbors import nontrivial_knn
from primitives.represent.descriptors import DescriptorSpec, segment_descriptor, window_descriptors
from primitives.represent.features import FeatureLayout
from primitives.represent.pca import fit_pca
from primitives.represent.substructures import (
    Substructure,
    default_substructures,
    parse_substructures,
    resolve,
)
from primitives.segment.segmentation import fixed_windows, velocity_segments
from primitives.segment.spans import Segment, TrainingRange
from primitives.units.clustering import kmeans, relabel_by_size, sweep_and_prune_clusters
from primitives.vocab.file import (
    FORMAT_VERSION,
    Manifest,
    MotionEntry,
    SubstructureEntry,
    UnitEntry,
)
from primitives.vocab.model import SubstructureModel, Vocabulary

__all__ = ["Progress", "TrainerConfig", "train"]

Progress = Callable[[str, float], None]

#: Longest median segment duration, seconds, that ``segmentation="auto"`` takes as atomic
#: actions (used as given); longer labelled ranges are runs of repetitions and are windowed.
ATOMIC_SECONDS = 2.5
#: Default division of edges between consecutive points (adjacent temporal neighbours). For
#: overlapping windows, nested cross-validation on the CMU training trials chose 10
#: (``bench/tune.py``). For segments, 1 (Jenkins' setting for segmented data): consecutive
#: segments are different actions, and pulling them together merged an action into the one
#: performed before it (on the synthetic performance, assume-posture into the preceding wave).
WINDOWS_C_ATN = 10.0
SEGMENTS_C_ATN = 1.0


class TrainerConfig(BaseModel):
    """Settings of :func:`train`; every default is the project's documented choice.

    See the README ("Method and defaults") for how each default was chosen.
    """

    model_config = ConfigDict(extra="forbid")

    substructures: str | None = Field(
        default=None, description="preset name or 'name=bone,...;name=...'; default: by skeleton"
    )
    segmentation: Literal["auto", "labels", "windows", "velocity"] = Field(
        default="auto",
        description="auto: the given segments when they are whole files or atomic (median <= 2.5 s), else windows",
    )
    window_seconds: float = Field(default=0.5, gt=0, description="window length (windows mode)")
    hop_seconds: float = Field(default=0.1, gt=0, description="window spacing (windows mode)")
    max_points: int = Field(default=6000, ge=10, description="the hop grows to stay below this")
    descriptor_samples: int = Field(default=8, ge=2)
    descriptor_spread: float = Field(default=8.0, ge=0)
    pca_components: int = Field(default=40, ge=1)
    pca_variance: float = Field(default=0.99, gt=0, le=1)
    n_components: int = Field(default=5, ge=1)
    n_neighbors: int = Field(default=3, ge=1)
    nontrivial_window: int | None = Field(
        default=None, ge=0, description="points; default: the windows a window overlaps, else 0"
    )
    c_ctn: float = Field(default=10.0, gt=0)
    c_atn: float | None = Field(
        default=None,
        gt=0,
        description="default: 10 for windows (nested CV on CMU), 1 for segments (Jenkins' segmented setting)",
    )
    phase_velocity_weight: float | None = Field(default=None, gt=0)
    n_landmarks: int | None = Field(default=None, ge=2)
    n_projection_landmarks: int = Field(default=1000, ge=2)
    clustering: Literal["sweep-prune", "kmeans"] = "sweep-prune"
    n_clusters: int | None = Field(default=None, ge=1, description="k-means only")
    cluster_radius: float | None = Field(default=None, gt=0)
    cluster_min_core: int | None = Field(default=None, ge=1)
    recognize_neighbors: int = Field(default=1, ge=1)
    unknown_quantile: float = Field(default=0.95, gt=0, le=1)
    unknown_factor: float = Field(default=1.0, gt=0)
    primitive_samples: int = Field(default=32, ge=2, description="frames of a time-normalized primitive instance")
    primitive_instances: int = Field(default=24, ge=1, description="instances kept per primitive")
    behavior_iterations: int = Field(default=4, ge=0, description="further embeddings for behaviors; 0: none")
    seed: int = 0


def _check_motions(motions: Sequence[Motion]) -> None:
    if not motions:
        raise ValueError("motions is empty: nothing to train on")
    first = motions[0]
    for m in motions[1:]:
        if m.channels != first.channels:
            raise ValueError(
                f"motion {m.name!r} has another channel layout than {first.name!r} "
                f"({len(m.channels)} vs {len(first.channels)} channels)"
            )
        if not math.isclose(m.fps, first.fps, rel_tol=1e-6):
            raise ValueError(f"motion {m.name!r} has {m.fps} fps, {first.name!r} has {first.fps}")
        if m.euler != first.euler:
            raise ValueError(f"motion {m.name!r} uses {m.euler} Euler angles, {first.name!r} {first.euler}")


def _segments(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    mode: str,
    feats: list[list[np.ndarray]],
) -> tuple[list[Segment], int, int]:
    fps = motions[0].fps
    length = max(2, round(config.window_seconds * fps))
    hop = max(1, round(config.hop_seconds * fps))
    total = sum(((r.stop or motions[r.motion].n_frames) - (r.start or 0)) for r in ranges)
    if mode == "windows" and total / hop > config.max_points:
        hop = math.ceil(total / config.max_points)
    out: list[Segment] = []
    for r in ranges:
        start = r.start or 0
        stop = r.stop if r.stop is not None else motions[r.motion].n_frames
        if not 0 <= start < stop <= motions[r.motion].n_frames:
            raise ValueError(
                f"range [{start}, {stop}) is outside motion {motions[r.motion].name!r} "
                f"({motions[r.motion].n_frames} frames)"
            )
        if mode == "labels":
            out.append(Segment(r.motion, start, stop, r.label))
        elif mode == "velocity":
            body = np.hstack([f[start:stop] for f in feats[r.motion]])
            out.extend(velocity_segments(body, fps, r.motion, start, r.label))
    if mode == "windows":
        out = _span_windows(motions, ranges, length, hop)
    out.sort(key=lambda s: (s.motion, s.start))
    if mode != "windows":
        # Streaming windows as long as a typical given (or found) segment.
        length = int(np.median([s.length for s in out]))
    return out, length, hop


def _span_windows(motions: Sequence[Motion], ranges: Sequence[TrainingRange], length: int, hop: int) -> list[Segment]:
    """Windows sliding over each contiguous span of labelled frames, labelled at their centre.

    Adjacent ranges of one motion form one span, so a performance stays one sequence across its
    label changes and the windows over transitions are kept.
    """
    out: list[Segment] = []
    for motion in sorted({r.motion for r in ranges}):
        n = motions[motion].n_frames
        labels = np.full(n, None, dtype=object)
        covered = np.zeros(n, dtype=bool)
        for r in ranges:
            if r.motion == motion:
                a, b = r.start or 0, r.stop if r.stop is not None else n
                labels[a:b] = r.label
                covered[a:b] = True
        edges = np.flatnonzero(np.diff(np.r_[0, covered.astype(np.int8), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            for w in fixed_windows(int(b - a), length, hop, motion, int(a)):
                out.append(Segment(motion, w.start, w.stop, labels[(w.start + w.stop - 1) // 2]))
    return out


def _sequences(segments: list[Segment]) -> np.ndarray:
    # Consecutive points share a sequence while they follow each other in one motion.
    seq = np.zeros(len(segments), dtype=np.int64)
    for i in range(1, len(segments)):
        a, b = segments[i - 1], segments[i]
        contiguous = a.motion == b.motion and b.start <= a.stop
        seq[i] = seq[i - 1] + (0 if contiguous else 1)
    return seq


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


def train(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange] | None = None,
    config: TrainerConfig | None = None,
    progress: Progress | None = None,
) -> Vocabulary:
    """Derive a vocabulary of action units.

    Parameters
    ----------
    motions : sequence of Motion
        Training motions, all with one channel layout and frame rate.
    ranges : sequence of TrainingRange, optional
        What to train on (with labels to name units); default: every motion whole, unlabeled.
    config : TrainerConfig, optional
    progress : callable(stage, fraction), optional
        Called as training advances.

    Returns
    -------
    Vocabulary
    """
    config = config or TrainerConfig()
    report = progress or (lambda stage, fraction: None)
    _check_motions(motions)
    if ranges is None:
        ranges = [TrainingRange(i) for i in range(len(motions))]
    if not ranges:
        raise ValueError("ranges is empty: nothing to train on")
    first = motions[0]
    substructures: tuple[Substructure, ...] = resolve(
        parse_substructures(config.substructures) if config.substructures else default_substructures(first.bones),
        first.bones,
    )
    layouts = [FeatureLayout.from_channels(first.channels, s.bones, first.euler) for s in substructures]
    report("features", 0.0)
    feats = []
    for i, m in enumerate(motions):
        feats.append([lay.transform(m.values) for lay in layouts])
        report("features", (i + 1) / len(motions))
    mode = config.segmentation
    if mode == "auto":
        whole = all(r.start is None and r.stop is None for r in ranges)
        lengths = [((r.stop or motions[r.motion].n_frames) - (r.start or 0)) / first.fps for r in ranges]
        mode = "labels" if whole or float(np.median(lengths)) <= ATOMIC_SECONDS else "windows"
    segments, length, hop = _segments(motions, ranges, config, mode, feats)
    if len(segments) < max(3, config.n_components + 2):
        raise ValueError(f"only {len(segments)} training segments; need at least {max(3, config.n_components + 2)}")
    sequence = _sequences(segments)
    spec = DescriptorSpec(config.descriptor_samples, config.descriptor_spread)
    window = config.nontrivial_window
    if window is None:
        window = math.ceil(length / hop) if mode == "windows" else 0
    c_atn = config.c_atn if config.c_atn is not None else (WINDOWS_C_ATN if mode == "windows" else SEGMENTS_C_ATN)
    models: list[SubstructureModel] = []
    entries: list[SubstructureEntry] = []
    n = len(segments)
    for k, (sub, layout) in enumerate(zip(substructures, layouts, strict=True)):
        report(f"embed {sub.name}", k / len(substructures))
        desc = _descriptors(segments, feats, k, spec, mode, length)
        mean, comps = fit_pca(desc, config.pca_components, config.pca_variance)
        points = (desc - mean) @ comps
        iso = STIsomap(
            n_components=min(config.n_components, n - 2),
            n_neighbors=min(config.n_neighbors, n - 1),
            nontrivial_window=window,
            c_ctn=config.c_ctn,
            c_atn=c_atn,
            phase_velocity_weight=config.phase_velocity_weight,
            n_landmarks=config.n_landmarks if config.n_landmarks and config.n_landmarks < n else None,
            n_projection_landmarks=config.n_projection_landmarks,
            random_state=config.seed,
        )
        with warnings.catch_warnings():
            # Reported in the manifest (graph "components") instead of as a warning.
            warnings.simplefilter("ignore", DisconnectedGraphWarning)
            iso.fit(points, sequence=sequence)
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
                graph={k2: int(v) for k2, v in iso.graph_counts_.items()},
            )
        )
    report("cluster", 0.0)
    body = np.hstack([m.embedding / m.scale for m in models])
    if config.clustering == "kmeans":
        n_clusters = config.n_clusters or len({s.label for s in segments if s.label}) or 8
        units = kmeans(body, min(n_clusters, n), seed=config.seed)
        units = relabel_by_size(units)
        cluster_info: dict[str, object] = {"method": "kmeans", "k": int(n_clusters)}
    else:
        result = sweep_and_prune_clusters(body, radius=config.cluster_radius, min_core=config.cluster_min_core)
        units = result.labels
        cluster_info = {"method": "sweep-prune", "radius": result.radius, "min_core": result.min_core}
    labels = sorted({s.label for s in segments if s.label is not None})
    label_index = {name: i for i, name in enumerate(labels)}
    point_labels = np.array([label_index.get(s.label, -1) if s.label else -1 for s in segments])
    unit_entries = _name_units(units, segments)
    unknown = _unknown_distance(np.hstack([m.projector.train for m in models]), sequence, segments, window, config)
    report("cluster", 1.0)
    body_embedding = np.hstack([m.embedding / m.scale for m in models])
    extra, extra_arrays = _primitives_and_behaviors(
        motions, segments, sequence, units, body_embedding, unit_entries, config, report
    )
    if mode != "windows":
        stream_points, stream_units, stream_motion = _stream_reference(
            motions, feats, segments, units, models, spec, length, max(1, round(config.hop_seconds * first.fps))
        )
        extra_arrays["stream/points"] = stream_points
        extra_arrays["stream/units"] = stream_units
        order = np.argsort(stream_motion, kind="stable")
        extra["stream_unknown_distance"] = _unknown_distance(
            stream_points[order], stream_motion[order], [Segment(int(m), 0, 1) for m in stream_motion[order]], 0, config
        )
    manifest = Manifest(
        format_version=FORMAT_VERSION,
        created=datetime.now(UTC).isoformat(timespec="seconds"),
        # The settings as used: defaults that depend on the segmentation resolved.
        trainer=config.model_dump() | {"c_atn": c_atn, "nontrivial_window": window},
        fps=first.fps,
        channels=list(first.channels),
        euler=first.euler,
        substructures=entries,
        descriptor_samples=spec.n_samples,
        descriptor_spread=spec.spread_weight,
        segmentation=mode,
        window_frames=length,
        hop_frames=hop,
        motions=[MotionEntry(name=m.name, n_frames=m.n_frames) for m in motions],
        labels=labels,
        units=unit_entries,
        unknown_distance=unknown,
        n_points=n,
        clustering=cluster_info,
        extra=extra,
    )
    return Vocabulary(
        manifest=manifest,
        substructures=models,
        segments=np.array([[s.motion, s.start, s.stop] for s in segments], dtype=np.int64),
        sequence=sequence,
        units=units,
        point_labels=point_labels,
        extra_arrays=extra_arrays,
    )


def _stream_reference(
    motions: Sequence[Motion],
    feats: list[list[np.ndarray]],
    segments: list[Segment],
    units: np.ndarray,
    models: list[SubstructureModel],
    spec: DescriptorSpec,
    length: int,
    hop: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sliding windows over the training segments' frames, for streaming recognition.

    A vocabulary of whole segments is compared, live, with windows that straddle action
    boundaries; these reference windows are cut the same way. Each takes the unit of the
    segment its last frame lies in (what a causal recognizer should say at that frame).
    """
    points, out_units, out_motion = [], [], []
    for motion in sorted({s.motion for s in segments}):
        members = [i for i, s in enumerate(segments) if s.motion == motion]
        frame_unit = np.full(motions[motion].n_frames, -1, dtype=np.int64)
        for i in members:
            frame_unit[segments[i].start : segments[i].stop] = units[i]
        ends = np.flatnonzero(frame_unit >= 0)[::hop]
        if ends.size == 0:
            continue
        reduced = [m.reduce(window_descriptors(feats[motion][k], ends, length, spec)) for k, m in enumerate(models)]
        points.append(np.hstack(reduced))
        out_units.append(frame_unit[ends])
        out_motion.append(np.full(len(ends), motion))
    return np.vstack(points), np.concatenate(out_units), np.concatenate(out_motion)


def max_frame_step(motions: Sequence[Motion]) -> float:
    """Largest frame-to-frame change of any joint angle in the motions (degrees, whole turns unwrapped)."""
    steps = [
        np.abs(np.diff(np.unwrap(m.values, period=360.0, axis=0), axis=0)).max() for m in motions if m.n_frames > 1
    ]
    return float(max(steps)) if steps else 1.0


def _primitives_and_behaviors(
    motions: Sequence[Motion],
    segments: list[Segment],
    sequence: np.ndarray,
    units: np.ndarray,
    body_embedding: np.ndarray,
    unit_entries: list[UnitEntry],
    config: TrainerConfig,
    report: Progress,
) -> tuple[dict[str, object], dict[str, np.ndarray]]:
    from primitives.synthesis.action import ActionPrimitive
    from primitives.synthesis.behavior import behavior_units_of, derive_behaviors

    arrays: dict[str, np.ndarray] = {}
    fps = motions[0].fps
    summary = []
    for entry in unit_entries:
        report("primitives", entry.id / len(unit_entries))
        members = np.flatnonzero(units == entry.id)
        trajectories = [motions[segments[i].motion].values[segments[i].start : segments[i].stop] for i in members]
        primitive = ActionPrimitive.from_segments(
            entry.id,
            entry.name,
            trajectories,
            body_embedding[members],
            fps,
            config.primitive_samples,
            config.primitive_instances,
        )
        arrays.update(primitive.to_arrays(f"primitive/{entry.id}"))
        _pre, pre_r = primitive.precondition
        _post, post_r = primitive.postcondition
        summary.append(
            {
                "unit": entry.id,
                "name": entry.name,
                "instances": len(primitive.instances),
                "params": int(primitive.params.shape[1]),
                "duration_s": [round(float(primitive.durations.min()), 3), round(float(primitive.durations.max()), 3)],
                "pre_radius_deg": round(pre_r, 2),
                "post_radius_deg": round(post_r, 2),
            }
        )
    extra: dict[str, object] = {"primitives": summary, "max_step_degrees": max_frame_step(motions)}
    if config.behavior_iterations > 0 and len(segments) > 8:
        report("behaviors", 0.0)
        behavior_units, last, history = behavior_units_of(body_embedding, sequence, config.behavior_iterations)
        behaviors = derive_behaviors(units, sequence, behavior_units)
        names = [u.name for u in unit_entries]
        extra["behaviors"] = [b.manifest(names) for b in behaviors]
        extra["behavior_history"] = history
        arrays["behaviors/units"] = behavior_units.astype(np.int64)
        arrays["behaviors/embedding"] = last
        report("behaviors", 1.0)
    return extra, arrays


def _name_units(units: np.ndarray, segments: list[Segment]) -> list[UnitEntry]:
    entries = []
    used: Counter[str] = Counter()
    for unit in range(int(units.max()) + 1):
        members = np.flatnonzero(units == unit)
        counts: Counter[str] = Counter(label for i in members if (label := segments[i].label) is not None)
        if counts:
            top, top_count = counts.most_common(1)[0]
            used[top] += 1
            name = top if used[top] == 1 else f"{top}#{used[top]}"
            purity: float | None = top_count / len(members)
        else:
            name, purity = f"unit-{unit}", None
        entries.append(UnitEntry(id=unit, name=name, size=len(members), purity=purity, label_counts=dict(counts)))
    return entries


def _unknown_distance(
    body: np.ndarray, sequence: np.ndarray, segments: list[Segment], window: int, config: TrainerConfig
) -> float:
    """How far from the training points new motion of a known action typically lies.

    With several training motions: each point's distance to the nearest point of another
    motion (a new performance of a known action is like another training motion). With one:
    its nearest non-trivial neighbour. The threshold is ``unknown_factor`` times the
    ``unknown_quantile`` of those distances.
    """
    motion = np.array([s.motion for s in segments])
    if len(np.unique(motion)) > 1:
        # Neighbours "trivial" when in the same motion: sequence = motion, window = every point.
        order = np.argsort(motion, kind="stable")
        _, dist = nontrivial_knn(body[order], 1, motion[order], np.zeros(len(order), dtype=np.int64), 1)
    else:
        position = positions(sequence)
        _, dist = nontrivial_knn(body, 1, sequence, position, window)
    finite = dist[:, 0][np.isfinite(dist[:, 0])]
    if finite.size == 0:
        return 1.0
    return float(max(np.quantile(finite, config.unknown_quantile) * config.unknown_factor, 1e-9))
