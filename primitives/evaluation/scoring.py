"""Scoring a trained vocabulary on labelled ranges of motions, as ``primitives evaluate`` reports it.

Segment mode classifies each range (:func:`~primitives.recognize.recognizer.classify_segment`);
stream mode feeds each motion frame by frame (:func:`~primitives.recognize.whole.recognize`)
and scores every labelled frame. Nothing here trains, so the evaluation contract and the
trainer's model selection (:mod:`primitives.evaluation.selection`) both use it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from primitives.data.motion import Motion
from primitives.evaluation.metrics import auroc, macro_f1
from primitives.evaluation.report import OpenSetScores, RangeScores
from primitives.evaluation.segmental import labelled_spans, segmentation_scores
from primitives.recognize.recognizer import classify_segment
from primitives.recognize.whole import Recognition, recognize_each
from primitives.segment.spans import TrainingRange
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary, base_label

__all__ = ["score_ranges", "score_ranges_each"]


def score_ranges(
    vocab: Vocabulary, motions: Sequence[Motion], ranges: Sequence[TrainingRange], stream: bool = False
) -> RangeScores:
    """Score a trained vocabulary on labelled ranges of motions (the scores of :func:`evaluate_vocabulary`).

    Segment mode classifies each range; stream mode feeds each motion frame by frame and scores
    its labelled frames.
    """
    return _score_streams([vocab], motions, ranges)[0] if stream else _score_segments(vocab, motions, ranges)


def score_ranges_each(
    vocabs: Sequence[Vocabulary], motions: Sequence[Motion], ranges: Sequence[TrainingRange], stream: bool = False
) -> list[RangeScores]:
    """:func:`score_ranges` of each of ``vocabs``, one vocabulary under several decoder settings
    (:meth:`~primitives.vocab.vocabulary.Vocabulary.decoder_only_differs`): streamed, each
    window is described once for all (:func:`~primitives.recognize.whole.recognize_each`)."""
    if stream:
        return _score_streams(vocabs, motions, ranges)
    return [_score_segments(v, motions, ranges) for v in vocabs]


def _open_set(
    truth: np.ndarray, predicted: np.ndarray, distance: np.ndarray, ratio: np.ndarray, known: np.ndarray
) -> OpenSetScores:
    """Unknown detection: recall on unseen labels, false unknowns on known ones, AUROC of the
    distance and of the novelty that the vocabulary's rule decides by (``ratio``)."""
    return {
        "unknown_recall": float(np.mean(predicted[~known] == UNKNOWN)) if (~known).any() else None,
        "false_unknown_rate": float(np.mean(predicted[known] == UNKNOWN)) if known.any() else None,
        "unknown_auroc": auroc(distance, ~known),
        "unknown_auroc_rule": auroc(ratio, ~known),
    }


def _score_segments(vocab: Vocabulary, motions: Sequence[Motion], ranges: Sequence[TrainingRange]) -> RangeScores:
    truth, predicted, distance, ratio, seconds = [], [], [], [], []
    for r in ranges:
        m = motions[r.motion]
        start, stop = r.start or 0, r.stop if r.stop is not None else m.n_frames
        t0 = time.perf_counter()
        decision = classify_segment(vocab, m.values[start:stop])
        seconds.append(time.perf_counter() - t0)
        truth.append(str(r.label))
        predicted.append(base_label(decision.label))
        distance.append(decision.distance)
        ratio.append(decision.rule_novelty)
    truth_a, pred_a = np.array(truth), np.array(predicted)
    known = np.isin(truth_a, vocab.manifest.labels)
    return {
        "n_test": len(ranges),
        "units": vocab.manifest.training.units,
        "accuracy": float(np.mean(truth_a == pred_a)),
        "macro_f1": macro_f1(truth, predicted),
        "predict_ms_per_segment": 1000.0 * float(np.mean(seconds)),
        **_open_set(truth_a, pred_a, np.array(distance), np.array(ratio), known),
    }


def _score_streams(
    vocabs: Sequence[Vocabulary], motions: Sequence[Motion], ranges: Sequence[TrainingRange]
) -> list[RangeScores]:
    """The stream scores of each of ``vocabs``, which differ in their decoders only."""
    labels_per_motion: dict[int, np.ndarray] = {}
    for r in ranges:
        m = motions[r.motion]
        lab = labels_per_motion.setdefault(r.motion, np.full(m.n_frames, "", dtype=object))
        lab[(r.start or 0) : (r.stop if r.stop is not None else m.n_frames)] = r.label
    seen: list[list[Recognition]] = [[] for _ in vocabs]
    for index in labels_per_motion:
        for mine, recognized in zip(seen, recognize_each(vocabs, motions[index].values), strict=True):
            mine.append(recognized)
    truths = list(labels_per_motion.values())
    return [_stream_scores(v, ranges, truths, mine) for v, mine in zip(vocabs, seen, strict=True)]


def _stream_scores(
    vocab: Vocabulary, ranges: Sequence[TrainingRange], truths: list[np.ndarray], seen_all: list[Recognition]
) -> RangeScores:
    """The stream scores of one vocabulary's recognitions of the motions labelled ``truths``."""
    truth, predicted, by_onset, distance, ratio, latencies, spans, onset_spans = [], [], [], [], [], [], [], []
    novelty: list[np.ndarray] = []
    lag = 0.0
    for lab, seen in zip(truths, seen_all, strict=True):
        lag = seen.lag_seconds
        latencies.append(seen.seconds)
        labelled = lab != ""
        truth.append(lab[labelled])
        predicted.append(seen.labels[labelled])
        by_onset.append(seen.by_onset[labelled])
        distance.append(seen.distances[labelled])
        ratio.append(np.array([d.rule_novelty for d in seen.decisions])[labelled])
        if seen.novelty is not None:
            novelty.append(seen.novelty[labelled])
        spans += [(lab[a:b], seen.labels[a:b]) for a, b in labelled_spans(labelled)]
        onset_spans += [(lab[a:b], seen.by_onset[a:b]) for a, b in labelled_spans(labelled)]
    truth_a, pred_a = np.concatenate(truth).astype(str), np.concatenate(predicted).astype(str)
    onset_a = np.concatenate(by_onset).astype(str)
    known = np.isin(truth_a, vocab.manifest.labels)
    lat = np.concatenate(latencies) * 1000.0
    placed = segmentation_scores(onset_spans, set(vocab.manifest.labels))
    return {
        "n_test": len(ranges),
        "units": vocab.manifest.training.units,
        "accuracy": float(np.mean(truth_a == pred_a)),
        "accuracy_known": float(np.mean(truth_a[known] == pred_a[known])) if known.any() else None,
        "accuracy_known_by_onset": float(np.mean(truth_a[known] == onset_a[known])) if known.any() else None,
        **_open_set(truth_a, pred_a, np.concatenate(distance), np.concatenate(ratio), known),
        "macro_f1": macro_f1(list(truth_a), list(pred_a)),
        **segmentation_scores(spans, set(vocab.manifest.labels)),
        # The frames as the action events place them (with a revising decoder: as revised).
        "edit_score_by_onset": placed["edit_score"],
        "f1_at_50_by_onset": placed["f1_at_50"],
        "n_runs_by_onset": placed["n_runs"],
        # The evidence and segments decoders' novelty, summed over time, beside the distance's.
        "unknown_auroc_decoder": auroc(np.concatenate(novelty), ~known) if novelty else None,
        "n_test_frames": int(truth_a.size),
        "n_unknown_frames": int((~known).sum()),
        "latency_ms_p50": float(np.percentile(lat, 50)),
        "latency_ms_p99": float(np.percentile(lat, 99)),
        "decoder": vocab.recognizer.decoder,
        "decoder_lag_s": lag,
    }
