"""Training stage 5: how far from the training points known motion lies (the ``unknown`` rule).

The recognizer calls a window ``unknown`` when it lies farther from every reference point than
the vocabulary's threshold. For the training points the threshold comes from their distances to
other groups (actors, subjects; with one group, to other training motions). A vocabulary of
whole segments also gets stream reference windows (cut as a live window is) with a threshold of
their own. New open-set calibrations plug in here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from primitives.data.motion import Motion
from primitives.isomap.graph import positions
from primitives.isomap.neighbors import nearest_other_group, nontrivial_knn
from primitives.represent.descriptors import DescriptorSpec, window_descriptors
from primitives.segment.spans import Segment
from primitives.training.config import TrainerConfig
from primitives.training.embedding import Embedding
from primitives.training.representation import Representation
from primitives.training.segmentation import Segmentation
from primitives.training.units import Units
from primitives.vocab.parts import StreamReference, SubstructureModel

__all__ = ["Calibration", "calibrate", "conformal_threshold"]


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
    """

    unknown_distance: float
    stream: StreamReference | None
    stream_unknown_distance: float | None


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
    if seg.mode == "windows":
        return Calibration(unknown, None, None)
    hop = max(1, round(config.hop_seconds * rep.fps))
    points, point_units, point_motion = _stream_reference(
        motions, rep.features, seg.segments, units.of_point, emb.models, emb.spec, seg.length, hop
    )
    stream_unknown = _unknown_distance(points, seg.motion_groups[point_motion], point_motion, point_motion, 0, config)
    return Calibration(unknown, StreamReference(points, point_units), stream_unknown)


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
    finite = dist[np.isfinite(dist)]
    if finite.size == 0:
        return 1.0
    if config.false_unknown is not None:
        level = conformal_threshold(finite, config.false_unknown)
    else:
        level = float(np.quantile(finite, config.unknown_quantile))
    return float(max(level * config.unknown_factor, 1e-9))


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
