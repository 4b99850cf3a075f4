"""Training stage 4: action units from the body-level embedding, named after their members' labels.

With ``TrainerConfig.units = "labels"`` each training label is one unit instead (a labelled
vocabulary): the embedding, primitives, behaviors and recognition are unchanged.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from primitives.errors import TrainingDataError
from primitives.segment.spans import Segment
from primitives.training.config import TrainerConfig
from primitives.training.embedding import Embedding
from primitives.training.progress import Progress
from primitives.training.segmentation import Segmentation
from primitives.units.agglomeration import ward_clusters
from primitives.units.clustering import kmeans, relabel_by_size, sweep_and_prune_clusters
from primitives.units.merging import merge_across_groups
from primitives.units.splitting import split_by_label
from primitives.vocab.manifest import ClusteringEntry, UnitEntry

__all__ = ["UNIT_SETTINGS", "DerivedUnits", "Units", "cluster", "fixed_split", "median_run_frames"]

#: The ``TrainerConfig`` fields that only this stage reads: how the units are derived from the
#: embedding. Candidates that differ only in these can share the stages before it.
UNIT_SETTINGS: frozenset[str] = frozenset(
    {
        "clustering",
        "n_clusters",
        "group_merge",
        "label_split",
        "cluster_radius",
        "cluster_min_core",
        "cluster_min_share",
    }
)


@dataclass(frozen=True)
class Units:
    """The action units.

    Attributes
    ----------
    of_point : ndarray of shape (n_points,) of int
        Unit of each training point, ids by decreasing size.
    entries : list of UnitEntry
        One per unit: its name (majority label, else ``unit-<id>``), size and purity.
    clustering : ClusteringEntry
        How they were found.
    labels : list of str
        The training labels, sorted.
    point_labels : ndarray of shape (n_points,) of int
        Index into ``labels`` of each point, ``-1`` when unlabeled.
    """

    of_point: np.ndarray
    entries: list[UnitEntry]
    clustering: ClusteringEntry
    labels: list[str]
    point_labels: np.ndarray


#: Units derived from one embedding before their split by label, by the settings that derive
#: them (:func:`cluster`'s ``memo``): a candidate and its ``+split`` twin derive them once.
DerivedUnits = dict[str, tuple[np.ndarray, ClusteringEntry]]


def cluster(
    emb: Embedding, seg: Segmentation, config: TrainerConfig, report: Progress, memo: DerivedUnits | None = None
) -> Units:
    """Sweep-and-prune clustering of the body-level embedding (k-means or Ward when configured).

    Labels do not place the units: they name them afterwards, and their count is k-means' k
    and the fewest units Ward's silhouette may choose (left to itself it kept 2 units for 6
    exercises on a CMU fold). With ``units="labels"`` the units are the labels. ``memo``, kept
    by the caller across candidates of one embedding, holds the units before their split by
    label, so that splitting reuses them (the same units as deriving them again).

    Raises
    ------
    ValueError
        ``units="labels"`` with training points that have no label.
    """
    if config.units == "derived" and "auto" in (config.clustering, config.label_split):
        raise ValueError("clustering and label_split 'auto' are resolved by train() before the units are derived")
    report("cluster", 0.0)
    n = len(seg.segments)
    labels = sorted({s.label for s in seg.segments if s.label is not None})
    index = {name: i for i, name in enumerate(labels)}
    point_labels = np.array([index[s.label] if s.label else -1 for s in seg.segments], dtype=np.int64)
    key = config.model_copy(update={"label_split": "off"}).model_dump_json()
    if memo is not None and key in memo:
        of_point, info = memo[key][0].copy(), memo[key][1]
    else:
        of_point, info = _derive(emb, seg, config, labels, point_labels)
        if memo is not None:
            memo[key] = (of_point.copy(), info)
    if config.units == "derived" and config.label_split == "on":
        of_point = split_by_label(emb.body, of_point, point_labels, _min_size(n, config))
        info = info.model_copy(update={"k_split": int(of_point.max()) + 1})
    report("cluster", 1.0)
    durations = median_run_frames(of_point, seg.segments, seg.sequence)
    return Units(of_point, _name_units(of_point, seg.segments, durations), info, labels, point_labels)


def _derive(
    emb: Embedding, seg: Segmentation, config: TrainerConfig, labels: list[str], point_labels: np.ndarray
) -> tuple[np.ndarray, ClusteringEntry]:
    """The units of :func:`cluster` before their split by label, and how they were found."""
    n = len(seg.segments)
    if config.units == "labels":
        unlabelled = int(np.sum(point_labels < 0))
        if unlabelled or not labels:
            raise TrainingDataError(
                f"units 'labels' needs a label on every training point: {unlabelled} of {n} have none "
                "(train on a labels CSV, or use units 'derived')"
            )
        return relabel_by_size(point_labels), ClusteringEntry(method="labels", k=len(labels))
    if config.clustering == "kmeans":
        k = config.n_clusters or len({s.label for s in seg.segments if s.label}) or 8
        of_point = relabel_by_size(kmeans(emb.body, min(k, n), seed=config.seed))
        info = ClusteringEntry(method="kmeans", k=int(k))
    elif config.clustering == "ward":
        ward = ward_clusters(
            emb.body,
            k=config.n_clusters and min(config.n_clusters, n),
            min_size=_min_size(n, config),
            min_units=max(2, len(labels)),
        )
        of_point, info = ward.labels, ClusteringEntry(method="ward", k=ward.k)
    else:
        result = sweep_and_prune_clusters(
            emb.body, radius=config.cluster_radius, min_core=config.cluster_min_core, min_size=_min_size(n, config)
        )
        of_point = result.labels
        info = ClusteringEntry(method="sweep-prune", radius=result.radius, min_core=result.min_core)
    if config.group_merge is not None:
        groups = seg.motion_groups[[s.motion for s in seg.segments]]
        of_point, merges = merge_across_groups(emb.body, of_point, groups, config.group_merge)
        info = info.model_copy(update={"merges": merges})
    return of_point, info


def fixed_split(config: TrainerConfig) -> TrainerConfig:
    """``config`` with ``label_split: auto`` taken as ``off`` where the unit derivation is named:
    ``auto`` is chosen together with ``clustering: auto``, and a named derivation is split only
    when asked (``on``)."""
    if config.label_split == "auto" and config.clustering != "auto":
        return config.model_copy(update={"label_split": "off"})
    return config


def _min_size(n: int, config: TrainerConfig) -> int:
    """The smallest unit, in points: ``cluster_min_share`` of ``n``, at least 2."""
    # The tolerance keeps n * share exact where it is an integer (0.02 is not in binary).
    return max(2, math.floor(n * config.cluster_min_share + 1e-9))


def median_run_frames(units: np.ndarray, segments: list[Segment], sequence: np.ndarray) -> dict[int, float]:
    """Per unit, the median frames of its runs: consecutive points of one sequence in that unit.

    A run lasts from its first point's start to its last point's stop (overlapping windows
    count their frames once).
    """
    runs: dict[int, list[int]] = {}
    begin = 0
    for i in range(1, len(segments) + 1):
        if i < len(segments) and sequence[i] == sequence[i - 1] and units[i] == units[i - 1]:
            continue
        frames = segments[i - 1].stop - segments[begin].start
        runs.setdefault(int(units[begin]), []).append(max(frames, 1))
        begin = i
    return {unit: float(np.median(lengths)) for unit, lengths in runs.items()}


def _name_units(units: np.ndarray, segments: list[Segment], durations: dict[int, float]) -> list[UnitEntry]:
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
        entries.append(
            UnitEntry(
                id=unit,
                name=name,
                size=len(members),
                purity=purity,
                label_counts=dict(counts),
                median_frames=durations.get(unit),
            )
        )
    return entries
