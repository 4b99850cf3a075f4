"""Temporal action segmentation metrics (Lea et al., CVPR 2017): edit score and segmental F1@k.

A frame-label sequence is read as its segments, the maximal runs of one label. The edit score
compares the order of the predicted segments' labels with the true one (Levenshtein distance,
normalized by the longer of the two; 1 is the same order); it penalizes over-segmentation that
frame accuracy does not. Segmental F1 at an overlap ``k``: a predicted segment is a true
positive when its intersection over union with a true segment of its label is at least ``k``
and that true segment is not matched yet.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from primitives.evaluation.report import SegmentationScores
from primitives.vocab.vocabulary import UNKNOWN

__all__ = ["Run", "edit_score", "labelled_spans", "runs", "segmental_counts", "segmental_f1", "segmentation_scores"]


@dataclass(frozen=True)
class Run:
    """One segment of a frame-label sequence: frames ``start:stop`` labelled ``label``."""

    label: str
    start: int
    stop: int


def runs(labels: Sequence[str] | np.ndarray) -> list[Run]:
    """The maximal runs of one label, in order."""
    labels = np.asarray(labels, dtype=object)
    if labels.ndim != 1:
        raise ValueError(f"labels must be 1-D, got shape {labels.shape}")
    if labels.size == 0:
        return []
    change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    bounds = np.concatenate([[0], change, [labels.size]])
    return [Run(str(labels[a]), int(a), int(b)) for a, b in itertools.pairwise(bounds)]


def edit_score(predicted: Sequence[str] | np.ndarray, truth: Sequence[str] | np.ndarray) -> float:
    """1 - Levenshtein(predicted runs' labels, true runs' labels) / the longer run count."""
    p = [r.label for r in runs(predicted)]
    t = [r.label for r in runs(truth)]
    if not p and not t:
        return 1.0
    row = np.arange(len(t) + 1, dtype=np.int64)
    for i, a in enumerate(p, start=1):
        prev, row = row, np.empty_like(row)
        row[0] = i
        for j, b in enumerate(t, start=1):
            row[j] = min(prev[j] + 1, row[j - 1] + 1, prev[j - 1] + (a != b))
    return 1.0 - float(row[-1]) / max(len(p), len(t))


def segmental_counts(
    predicted: Sequence[str] | np.ndarray, truth: Sequence[str] | np.ndarray, overlap: float
) -> tuple[int, int, int]:
    """(true positives, false positives, false negatives) of the predicted runs at IoU ``overlap``."""
    if len(predicted) != len(truth):
        raise ValueError(f"predicted has {len(predicted)} frames, truth {len(truth)}")
    if not 0 < overlap <= 1:
        raise ValueError(f"overlap must be in (0, 1], got {overlap}")
    true_runs = runs(truth)
    matched = [False] * len(true_runs)
    tp = fp = 0
    for run in runs(predicted):
        best, best_iou = -1, 0.0
        for k, t in enumerate(true_runs):
            if t.label != run.label:
                continue
            inter = min(run.stop, t.stop) - max(run.start, t.start)
            if inter <= 0:
                continue
            iou = inter / (max(run.stop, t.stop) - min(run.start, t.start))
            if iou > best_iou:
                best, best_iou = k, iou
        if best >= 0 and best_iou >= overlap and not matched[best]:
            matched[best] = True
            tp += 1
        else:
            fp += 1
    return tp, fp, len(true_runs) - sum(matched)


def segmental_f1(predicted: Sequence[str] | np.ndarray, truth: Sequence[str] | np.ndarray, overlap: float) -> float:
    """Segmental F1 at IoU ``overlap`` (0 when nothing matches)."""
    tp, fp, fn = segmental_counts(predicted, truth, overlap)
    return 2.0 * tp / (2.0 * tp + fp + fn) if tp else 0.0


def labelled_spans(mask: np.ndarray) -> list[tuple[int, int]]:
    """The runs of True in ``mask`` as (start, stop)."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def segmentation_scores(spans: list[tuple[np.ndarray, np.ndarray]], known: set[str]) -> SegmentationScores:
    """Edit score and segmental F1@{10,25,50} over the labelled stretches (Lea et al. 2017).

    A true label absent from training counts as ``unknown``, so reporting it is a match. The
    edit score is the frame-weighted mean over stretches; the F1 counts are pooled.
    """
    edit, frames, n_runs, n_true = 0.0, 0, 0, 0
    counts = {k: np.zeros(3, dtype=np.int64) for k in (10, 25, 50)}
    for truth, predicted in spans:
        truth = np.array([t if t in known else UNKNOWN for t in truth], dtype=object)
        edit += edit_score(predicted, truth) * len(truth)
        frames += len(truth)
        n_runs += len(runs(predicted))
        n_true += len(runs(truth))
        for k in counts:
            counts[k] += segmental_counts(predicted, truth, k / 100)
    f1 = {k: float(2 * tp / (2 * tp + fp + fn)) if tp else 0.0 for k, (tp, fp, fn) in counts.items()}
    return {
        "edit_score": edit / frames if frames else None,
        "f1_at_10": f1[10],
        "f1_at_25": f1[25],
        "f1_at_50": f1[50],
        "n_runs": n_runs,
        "n_true_segments": n_true,
    }
