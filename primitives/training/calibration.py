"""Training stage 5: how far from the training points known motion lies (the ``unknown`` rule).

The recognizer calls a window ``unknown`` when it lies farther from every reference point than
the vocabulary's threshold. For the training points the threshold comes from their distances to
other groups (actors, subjects; with one group, to other training motions). A vocabulary of
whole segments also gets stream reference windows (cut as a live window is) with a threshold of
their own. New open-set calibrations plug in here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from primitives.data.motion import Motion
from primitives.errors import SettingsError
from primitives.isomap.graph import positions
from primitives.isomap.neighbors import nearest_other_group, nontrivial_knn, pairwise_sq_distances
from primitives.recognize.novelty import relative_novelty, unit_labels
from primitives.represent.descriptors import DescriptorSpec, window_descriptors
from primitives.segment.spans import Segment
from primitives.training.config import TrainerConfig
from primitives.training.embedding import Embedding
from primitives.training.representation import Representation
from primitives.training.segmentation import Segmentation
from primitives.training.units import Units
from primitives.vocab.parts import StreamReference, SubstructureModel
from primitives.vocab.vocabulary import base_label

__all__ = ["Calibration", "calibrate", "conformal_threshold", "group_threshold"]


@dataclass(frozen=True)
class Calibration:
    """The unknown thresholds and the stream reference.

    Attributes
    ----------
    unknown_distance : float
        Threshold for the training points.
    stream : StreamReference or None
        Reference windows (vocabularies of whole segments only).
    stream_unknown_distance : float or None
        Threshold for the stream reference windows.
    relative_unknown, stream_relative_unknown : float or None
        With ``novelty: relative``: the thresholds of the relative novelty
        (:func:`~primitives.recognize.novelty.relative_novelty`) for each.
    """

    unknown_distance: float
    stream: StreamReference | None
    stream_unknown_distance: float | None
    relative_unknown: float | None = None
    stream_relative_unknown: float | None = None


def calibrate(
    motions: Sequence[Motion],
    rep: Representation,
    seg: Segmentation,
    emb: Embedding,
    units: Units,
    config: TrainerConfig,
) -> Calibration:
    """Thresholds from the training data alone (no labels)."""
    body = np.hstack([m.projector.train for m in emb.models])
    motions_of = np.array([s.motion for s in seg.segments])
    unknown = _unknown_distance(
        body, seg.motion_groups[motions_of], motions_of, seg.sequence, seg.nontrivial_window, config
    )
    label_of = unit_labels([base_label(e.name) for e in units.entries])
    groups = seg.motion_groups[motions_of]
    relative = _relative_unknown(body, units.of_point, label_of, groups, motions_of, config)
    if seg.mode == "windows":
        return Calibration(unknown, None, None, relative)
    hop = max(1, round(config.hop_seconds * rep.fps))
    points, point_units, point_motion = _stream_reference(
        motions, rep.features, seg.segments, units.of_point, emb.models, emb.spec, seg.length, hop
    )
    stream_groups = seg.motion_groups[point_motion]
    stream_unknown = _unknown_distance(points, stream_groups, point_motion, point_motion, 0, config)
    stream_relative = _relative_unknown(points, point_units, label_of, stream_groups, point_motion, config)
    return Calibration(unknown, StreamReference(points, point_units), stream_unknown, relative, stream_relative)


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


def _unknown_distance(
    body: np.ndarray,
    groups: np.ndarray,
    motions: np.ndarray,
    sequence: np.ndarray,
    window: int,
    config: TrainerConfig,
) -> float:
    """How far from the training points new motion of a known action typically lies.

    With several groups (actors, subjects, sessions): each point's distance to the nearest point
    of another group, since a new performer of a known action is like another group, not like
    another take of the same performer. With one group but several motions: the distance to the
    nearest point of another motion. With one motion: its nearest non-trivial neighbour. The
    threshold is ``unknown_factor`` times the ``unknown_quantile`` of those distances, or with
    ``false_unknown`` set, times their split-conformal quantile (:func:`conformal_threshold`).
    """
    apart = groups if len(np.unique(groups)) > 1 else motions
    if len(np.unique(apart)) > 1:
        # Exact, however far: the points whose other group lies farthest set the quantile.
        dist = nearest_other_group(body, apart)
    else:
        dist = nontrivial_knn(body, 1, sequence, positions(sequence), window)[1][:, 0]
    finite = np.isfinite(dist)
    if not finite.any():
        return 1.0
    return _threshold(dist[finite], groups[finite], config)


def _relative_unknown(
    points: np.ndarray,
    point_units: np.ndarray,
    label_of: np.ndarray,
    groups: np.ndarray,
    motions: np.ndarray,
    config: TrainerConfig,
) -> float | None:
    """With ``novelty: relative``, the threshold of the relative novelty: its ``unknown_quantile``
    (or split-conformal quantile) over the training points, each scored by its distances to
    every label's points of *other* groups (other motions, with one group; five stretches of
    the points in order, with one motion), as a new performer's window would be. ``None`` with
    ``novelty: distance``."""
    if config.novelty != "relative":
        return None
    apart = groups if len(np.unique(groups)) > 1 else motions
    if len(np.unique(apart)) < 2:
        # One motion: five stretches of it, in order, stand in for other takes.
        apart = np.arange(points.shape[0]) * 5 // max(points.shape[0], 1)
    scores = relative_novelty(_other_group_label_distances(points, label_of[point_units], apart))
    informative = scores > 0  # points with fewer than two labels of other groups say nothing
    if not informative.any():
        raise SettingsError("novelty 'relative' needs at least two labels (or units) in other groups to compare")
    return _threshold(scores[informative], groups[informative], config)


def _other_group_label_distances(points: np.ndarray, point_labels: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Each point's distance (m, n_labels) to the nearest point of each label in another group."""
    n_labels = int(point_labels.max()) + 1
    sq = np.einsum("ij,ij->i", points, points)
    out = np.full((points.shape[0], n_labels), np.inf)
    for start in range(0, points.shape[0], 512):
        stop = min(points.shape[0], start + 512)
        d2 = pairwise_sq_distances(points[start:stop], points, sq)
        d2[groups[start:stop, None] == groups[None, :]] = np.inf
        for label in range(n_labels):
            columns = point_labels == label
            if columns.any():
                out[start:stop, label] = d2[:, columns].min(axis=1)
    return np.sqrt(out)


def _threshold(scores: np.ndarray, groups: np.ndarray, config: TrainerConfig) -> float:
    """``unknown_factor`` times the ``unknown_quantile`` of ``scores``, or with ``false_unknown``
    set their split-conformal quantile (:func:`conformal_threshold`); with ``unknown_calibration:
    groups`` and several groups (performers; not the motions of one), the largest of those levels
    over the groups (:func:`group_threshold`)."""
    if config.unknown_calibration == "groups" and len(np.unique(groups)) > 1:
        level = group_threshold(scores, groups, lambda s: _level(s, config))
    else:
        level = _level(scores, config)
    return float(max(level * config.unknown_factor, 1e-9))


def _level(scores: np.ndarray, config: TrainerConfig) -> float:
    if config.false_unknown is not None:
        return conformal_threshold(scores, config.false_unknown)
    return float(np.quantile(scores, config.unknown_quantile))


def group_threshold(scores: np.ndarray, groups: np.ndarray, level: Callable[[np.ndarray], float]) -> float:
    """The largest of each group's own threshold: no group exceeds its stated rate.

    Pooling every point's score calibrates for a new window of the groups already seen. A new
    performer is a new *group*: its windows share its body and style, so its scores shift
    together. Taking each group's level and then the largest treats groups, not points, as the
    exchangeable units (the two-layer setting of Dunn, Wasserman & Ramdas, 2022): a new group
    exchangeable with the ``K`` seen needs a level above all ``K`` with probability at most
    ``1 / (K + 1)``.

    Parameters
    ----------
    scores : ndarray of shape (n,)
        Finite scores, each of a point against the other groups.
    groups : ndarray of shape (n,)
        Each score's group.
    level : callable
        The threshold of one group's scores (a quantile, or the split-conformal threshold).
    """
    scores = np.asarray(scores, dtype=np.float64).ravel()
    groups = np.asarray(groups).ravel()
    if scores.shape != groups.shape or scores.size == 0:
        raise ValueError(f"scores and groups must be non-empty and of one shape, got {scores.shape} and {groups.shape}")
    return max(level(scores[groups == g]) for g in np.unique(groups))


def conformal_threshold(scores: np.ndarray, rate: float) -> float:
    """The split-conformal threshold: the ``ceil((n + 1)(1 - rate))``-th smallest of ``n`` scores.

    A new score exchangeable with the ``n`` exceeds it with probability at most ``rate``
    (Vovk et al.; Angelopoulos & Bates, 2021). With fewer than ``1 / rate - 1`` scores that
    index passes ``n``, and the largest score is taken (the guarantee then needs more data).
    Windows of one recording are not independent, so the held-out rate is to be measured,
    not assumed (``false_unknown_rate`` of ``primitives evaluate``).

    Parameters
    ----------
    scores : ndarray of shape (n,)
        Finite nonconformity scores (here: distances to the nearest point of another group).
    rate : float
        Target rate in (0, 1).
    """
    scores = np.sort(np.asarray(scores, dtype=np.float64).ravel())
    if scores.size == 0 or not np.all(np.isfinite(scores)):
        raise ValueError(f"scores must be finite and not empty, got {scores.size} values")
    if not 0 < rate < 1:
        raise ValueError(f"rate must be in (0, 1), got {rate}")
    rank = math.ceil((scores.size + 1) * (1 - rate) - 1e-9)
    return float(scores[min(rank, scores.size) - 1])
