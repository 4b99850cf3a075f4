"""The evaluation contract: ``primitives evaluate --train A.csv --test B.csv [--stream] --json``.

Training derives units from the training motions without their labels; the labels only name
the units. Segment mode classifies each test segment; stream mode feeds each test file frame by
frame through :class:`~primitives.recognize.recognizer.OnlineRecognizer` and scores every labelled frame.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from primitives.data.loading import LabeledData, load_labeled
from primitives.errors import TrainingDataError
from primitives.evaluation.metrics import adjusted_rand_index, hungarian_accuracy, normalized_mutual_information
from primitives.evaluation.report import CrossValidation, Evaluation, Fold, Selection, UnitAgreement, VocabularyScores
from primitives.evaluation.scoring import score_ranges
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress
from primitives.training.trainer import train
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["cross_validate", "evaluate", "evaluate_vocabulary", "score_ranges", "unit_agreement"]


def unit_agreement(vocab: Vocabulary) -> UnitAgreement:
    """How the units agree with the training labels (labelled points only).

    ``ari`` and ``nmi`` over the points; ``hungarian_accuracy``: the share of labelled training
    frames whose unit is their label's after the one-to-one matching of units to labels over
    all frames, and ``hungarian_accuracy_per_motion``: the mean over motions of that share with
    each motion matched on its own. A frame covered by several (overlapping) points takes the
    unit of the last.
    """
    labels = vocab.points.labels
    labelled = labels >= 0
    truth = labels[labelled]
    units = vocab.points.units[labelled]
    if truth.size == 0:
        nan = float("nan")
        return {"ari": nan, "nmi": nan, "hungarian_accuracy": nan, "hungarian_accuracy_per_motion": nan}
    frames = _frame_assignments(vocab.points.segments[labelled], truth, units)
    per_motion = [hungarian_accuracy(t, u) for t, u in frames]
    return {
        "ari": adjusted_rand_index(truth, units),
        "nmi": normalized_mutual_information(truth, units),
        "hungarian_accuracy": hungarian_accuracy(
            np.concatenate([t for t, _ in frames]), np.concatenate([u for _, u in frames])
        ),
        "hungarian_accuracy_per_motion": float(np.mean(per_motion)),
    }


def _frame_assignments(
    segments: np.ndarray, truth: np.ndarray, units: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per motion, the (label, unit) of every frame a labelled point covers."""
    out = []
    for motion in np.unique(segments[:, 0]):
        rows = np.flatnonzero(segments[:, 0] == motion)
        end = int(segments[rows, 2].max())
        label = np.full(end, -1)
        unit = np.full(end, -1)
        for r in rows:
            _, start, stop = segments[r]
            label[start:stop], unit[start:stop] = truth[r], units[r]
        covered = label >= 0
        out.append((label[covered], unit[covered]))
    return out


def evaluate_vocabulary(
    vocab: Vocabulary, test_csv: str | Path | LabeledData, stream: bool = False
) -> VocabularyScores:
    """Score a trained vocabulary on a labels CSV (or labelled data already loaded).

    Besides :func:`score_ranges`' keys: ``features`` (what motions are compared by) and, where
    ``features: auto`` chose them, ``features_reason`` (the candidates' inner means, or why no
    choice was made); ``novelty`` (the unknown rule) and, where ``novelty: auto`` chose it,
    ``novelty_reason``; ``novelty_features`` (the features of the novelty source that decides
    ``unknown``, or ``same``); ``unknown_calibration`` (``pooled`` or ``groups``, how its
    threshold was set); with ``stream`` and ``decoder: auto``, ``decoder_reason`` likewise;
    ``clustering``, how the vocabulary's units were derived, and ``label_split``, whether
    they were split by label; for ``auto``
    either ``clustering_scores``, ``clustering_criterion`` and ``clustering_units``
    (each candidate's mean unit count), or ``clustering_fallback``.
    """
    test = test_csv if isinstance(test_csv, LabeledData) else load_labeled(test_csv)
    out: VocabularyScores = {
        "clustering": vocab.manifest.clustering.method,
        "label_split": vocab.manifest.training.label_split,
        "features": vocab.manifest.training.features,
        "novelty": vocab.manifest.training.novelty,
        "novelty_features": source.training.features if (source := vocab.manifest.novelty_source) else "same",
        "unknown_calibration": vocab.manifest.training.unknown_calibration,
        **_selection(vocab),
        **score_ranges(vocab, test.motions, test.ranges, stream),
    }
    if vocab.manifest.features_reason:
        out["features_reason"] = vocab.manifest.features_reason
    if vocab.manifest.novelty_reason:
        out["novelty_reason"] = vocab.manifest.novelty_reason
    if stream and vocab.recognizer.decoder_reason:
        out["decoder_reason"] = vocab.recognizer.decoder_reason
    return out


def evaluate(
    train_csv: str | Path | LabeledData,
    test_csv: str | Path | LabeledData,
    stream: bool = False,
    config: TrainerConfig | None = None,
    progress: Progress | None = None,
    recognizer: RecognizerSettings | None = None,
) -> Evaluation:
    """Train on ``train_csv`` and score on ``test_csv``; the output of ``primitives evaluate``."""
    data = train_csv if isinstance(train_csv, LabeledData) else load_labeled(train_csv)
    t0 = time.perf_counter()
    vocab = train(data.motions, data.ranges, config, progress, recognizer)
    fit_seconds = time.perf_counter() - t0
    return {
        "n_train": len(data.ranges),
        "n_train_points": vocab.manifest.n_points,
        "n_units": vocab.n_units,
        **unit_agreement(vocab),
        "fit_seconds": fit_seconds,
        "stream": stream,
        **evaluate_vocabulary(vocab, test_csv, stream),
    }


def _selection(vocab: Vocabulary) -> Selection:
    """What ``clustering: auto`` did: each candidate's inner mean, or why it chose nothing."""
    chosen = vocab.manifest.clustering.selection
    if chosen is None:
        return {}
    if chosen.fallback is not None:
        return {"clustering_fallback": chosen.fallback}
    out: Selection = {"clustering_scores": dict(chosen.scores), "clustering_criterion": chosen.criterion}
    if chosen.units:
        # Vocabularies written before 2026-12-22 (format 2 too) record no unit counts.
        out["clustering_units"] = dict(chosen.units)
    return out


def cross_validate(
    csv_path: str | Path,
    stream: bool = False,
    config: TrainerConfig | None = None,
    progress: Progress | None = None,
    recognizer: RecognizerSettings | None = None,
    group_by: str | None = None,
) -> CrossValidation:
    """Leave one group out over a labels CSV: ``primitives evaluate --cv``.

    Groups come from the ``group`` column, or from the column ``group_by`` names; without
    either, every file is its own group. Each fold trains on the other groups (which are the
    calibration's groups too) and scores the held-out one.

    Returns
    -------
    CrossValidation
        ``folds``: one :func:`evaluate` object per group, with ``group``; ``mean``: the mean of
        every numeric key over the folds (``None`` where no fold has it); ``n_groups``; ``stream``.
    """
    data = load_labeled(csv_path, group_by)
    groups = data.groups
    if len(groups) < 2:
        raise TrainingDataError(f"{csv_path}: cross-validation needs at least 2 groups, found {len(groups)}")
    folds: list[Fold] = []
    for group in groups:
        train_part, test_part = data.split(group)
        folds.append({"group": group, **evaluate(train_part, test_part, stream, config, progress, recognizer)})
    return {"folds": folds, "mean": _mean(folds), "n_groups": len(groups), "stream": stream}


def _mean(folds: Sequence[Mapping[str, object]]) -> dict[str, float | None]:
    keys = list(
        dict.fromkeys(k for f in folds for k, v in f.items() if isinstance(v, int | float) and not isinstance(v, bool))
    )
    out: dict[str, float | None] = {}
    for key in keys:
        numbers = [v for v in (f.get(key) for f in folds) if isinstance(v, int | float) and not isinstance(v, bool)]
        values = [float(v) for v in numbers if math.isfinite(v)]
        out[key] = float(np.mean(values)) if values else None
    return out
