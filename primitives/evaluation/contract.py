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
from primitives.data.motion import Motion
from primitives.evaluation.metrics import (
    adjusted_rand_index,
    auroc,
    hungarian_accuracy,
    macro_f1,
    normalized_mutual_information,
)
from primitives.evaluation.report import (
    CrossValidation,
    Evaluation,
    Fold,
    OpenSetScores,
    RangeScores,
    Selection,
    UnitAgreement,
    VocabularyScores,
)
from primitives.evaluation.segmental import labelled_spans, segmentation_scores
from primitives.recognize.recognizer import OnlineRecognizer, classify_segment
from primitives.segment.spans import TrainingRange
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress
from primitives.training.trainer import train
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary, base_label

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

    Besides :func:`score_ranges`' keys: ``clustering``, how the vocabulary's units were derived,
    and for ``auto`` either ``clustering_scores``, ``clustering_criterion`` and ``clustering_units``
    (each candidate's mean unit count), or ``clustering_fallback``.
    """
    test = test_csv if isinstance(test_csv, LabeledData) else load_labeled(test_csv)
    return {
        "clustering": vocab.manifest.clustering.method,
        **_selection(vocab),
        **score_ranges(vocab, test.motions, test.ranges, stream),
    }


def score_ranges(
    vocab: Vocabulary, motions: Sequence[Motion], ranges: Sequence[TrainingRange], stream: bool = False
) -> RangeScores:
    """Score a trained vocabulary on labelled ranges of motions (the scores of :func:`evaluate_vocabulary`).

    Segment mode classifies each range; stream mode feeds each motion frame by frame and scores
    its labelled frames.
    """
    return _score_stream(vocab, motions, ranges) if stream else _score_segments(vocab, motions, ranges)


def _open_set(truth: np.ndarray, predicted: np.ndarray, distance: np.ndarray, known: np.ndarray) -> OpenSetScores:
    """Unknown detection: recall on unseen labels, false unknowns on known ones, AUROC of the distance."""
    return {
        "unknown_recall": float(np.mean(predicted[~known] == UNKNOWN)) if (~known).any() else None,
        "false_unknown_rate": float(np.mean(predicted[known] == UNKNOWN)) if known.any() else None,
        "unknown_auroc": auroc(distance, ~known),
    }


def _score_segments(vocab: Vocabulary, motions: Sequence[Motion], ranges: Sequence[TrainingRange]) -> RangeScores:
    truth, predicted, distance, seconds = [], [], [], []
    for r in ranges:
        m = motions[r.motion]
        start, stop = r.start or 0, r.stop if r.stop is not None else m.n_frames
        t0 = time.perf_counter()
        decision = classify_segment(vocab, m.values[start:stop])
        seconds.append(time.perf_counter() - t0)
        truth.append(str(r.label))
        predicted.append(base_label(decision.label))
        distance.append(decision.distance)
    truth_a, pred_a = np.array(truth), np.array(predicted)
    known = np.isin(truth_a, vocab.manifest.labels)
    return {
        "n_test": len(ranges),
        "units": vocab.manifest.training.units,
        "accuracy": float(np.mean(truth_a == pred_a)),
        "macro_f1": macro_f1(truth, predicted),
        "predict_ms_per_segment": 1000.0 * float(np.mean(seconds)),
        **_open_set(truth_a, pred_a, np.array(distance), known),
    }


def _score_stream(vocab: Vocabulary, motions: Sequence[Motion], ranges: Sequence[TrainingRange]) -> RangeScores:
    labels_per_motion: dict[int, np.ndarray] = {}
    for r in ranges:
        m = motions[r.motion]
        lab = labels_per_motion.setdefault(r.motion, np.full(m.n_frames, "", dtype=object))
        lab[(r.start or 0) : (r.stop if r.stop is not None else m.n_frames)] = r.label
    truth, predicted, by_onset, distance, latencies, spans = [], [], [], [], [], []
    for index, lab in labels_per_motion.items():
        recognizer = OnlineRecognizer(vocab)
        pred = np.empty(len(lab), dtype=object)
        # The same labels with every reported change moved back to the decoder's onset, as
        # the service's action events place it.
        onset = np.empty(len(lab), dtype=object)
        dist = np.empty(len(lab))
        reported, begun = None, 0
        for t, frame in enumerate(motions[index].values):
            t0 = time.perf_counter()
            decision = recognizer.push(frame)
            latencies.append(time.perf_counter() - t0)
            pred[t], dist[t] = base_label(decision.label), decision.distance
            if decision.label != reported:
                # Never before the start of the action it replaces (the service clips the same).
                begun = max(t - recognizer.onset_frames_ago, begun)
                onset[begun : t + 1] = pred[t]
                reported = decision.label
            else:
                onset[t] = pred[t]
        lag = recognizer.max_lag_seconds
        labelled = lab != ""
        truth.append(lab[labelled])
        predicted.append(pred[labelled])
        by_onset.append(onset[labelled])
        distance.append(dist[labelled])
        spans += [(lab[a:b], pred[a:b]) for a, b in labelled_spans(labelled)]
    truth_a, pred_a = np.concatenate(truth).astype(str), np.concatenate(predicted).astype(str)
    onset_a = np.concatenate(by_onset).astype(str)
    known = np.isin(truth_a, vocab.manifest.labels)
    lat = np.array(latencies) * 1000.0
    return {
        "n_test": len(ranges),
        "units": vocab.manifest.training.units,
        "accuracy": float(np.mean(truth_a == pred_a)),
        "accuracy_known": float(np.mean(truth_a[known] == pred_a[known])) if known.any() else None,
        "accuracy_known_by_onset": float(np.mean(truth_a[known] == onset_a[known])) if known.any() else None,
        **_open_set(truth_a, pred_a, np.concatenate(distance), known),
        "macro_f1": macro_f1(list(truth_a), list(pred_a)),
        **segmentation_scores(spans, set(vocab.manifest.labels)),
        "n_test_frames": int(truth_a.size),
        "n_unknown_frames": int((~known).sum()),
        "latency_ms_p50": float(np.percentile(lat, 50)),
        "latency_ms_p99": float(np.percentile(lat, 99)),
        "decoder": vocab.recognizer.decoder,
        "decoder_lag_s": lag,
    }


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
        raise ValueError(f"{csv_path}: cross-validation needs at least 2 groups, found {len(groups)}")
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
