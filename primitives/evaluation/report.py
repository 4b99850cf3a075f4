"""The objects of the evaluation contract, typed: what ``primitives evaluate --json`` prints.

Each is a :class:`~typing.TypedDict`, so a report is the JSON object itself (``json.dumps``
takes it as it is, and ``report["accuracy_known"]`` reads it), while the type checker knows
every key and its type. The keys and their meaning are the README's "Evaluation contract";
keys of one mode only are ``NotRequired``. (No ``from __future__ import annotations`` here: the
runtime reads ``NotRequired`` from the annotations, for ``__required_keys__`` and
``__optional_keys__``.)
"""

from typing import NotRequired, TypedDict

__all__ = [
    "CrossValidation",
    "Evaluation",
    "Fold",
    "OpenSetScores",
    "RangeScores",
    "SegmentationScores",
    "Selection",
    "UnitAgreement",
    "VocabularyScores",
]


class UnitAgreement(TypedDict):
    """How the derived units agree with the training labels (NaN without labelled points)."""

    ari: float
    nmi: float
    hungarian_accuracy: float
    hungarian_accuracy_per_motion: float


class OpenSetScores(TypedDict):
    """Unknown detection; ``None`` where the test data hold no unseen (or no known) label."""

    unknown_recall: float | None
    false_unknown_rate: float | None
    unknown_auroc: float | None
    unknown_auroc_rule: float | None


class SegmentationScores(TypedDict):
    """The recognized stream as a temporal action segmentation (Lea et al., CVPR 2017)."""

    edit_score: float | None
    f1_at_10: float
    f1_at_25: float
    f1_at_50: float
    n_runs: int
    n_true_segments: int


class RangeScores(OpenSetScores):
    """A vocabulary's scores on labelled ranges (:func:`~primitives.evaluation.contract.score_ranges`)."""

    n_test: int
    units: str
    accuracy: float
    macro_f1: float
    # segment mode
    predict_ms_per_segment: NotRequired[float]
    # stream mode
    accuracy_known: NotRequired[float | None]
    accuracy_known_by_onset: NotRequired[float | None]
    edit_score: NotRequired[float | None]
    f1_at_10: NotRequired[float]
    f1_at_25: NotRequired[float]
    f1_at_50: NotRequired[float]
    n_runs: NotRequired[int]
    n_true_segments: NotRequired[int]
    edit_score_by_onset: NotRequired[float | None]
    f1_at_50_by_onset: NotRequired[float]
    n_runs_by_onset: NotRequired[int]
    unknown_auroc_decoder: NotRequired[float | None]
    n_test_frames: NotRequired[int]
    n_unknown_frames: NotRequired[int]
    latency_ms_p50: NotRequired[float]
    latency_ms_p99: NotRequired[float]
    decoder: NotRequired[str]
    decoder_lag_s: NotRequired[float]


class Selection(TypedDict, total=False):
    """What ``clustering: auto`` did: each candidate's inner mean and the criterion, or why it chose nothing."""

    clustering_scores: dict[str, float]
    clustering_criterion: str | None
    clustering_units: dict[str, float]
    clustering_fallback: str


class VocabularyScores(RangeScores):
    """``primitives evaluate --vocab FILE --test B.csv``: the scores and how the units were derived."""

    clustering: str
    label_split: NotRequired[str]
    features: NotRequired[str]
    features_reason: NotRequired[str]
    novelty: NotRequired[str]
    novelty_reason: NotRequired[str]
    novelty_features: NotRequired[str]
    unknown_calibration: NotRequired[str]
    decoder_reason: NotRequired[str]
    clustering_scores: NotRequired[dict[str, float]]
    clustering_criterion: NotRequired[str | None]
    clustering_units: NotRequired[dict[str, float]]
    clustering_fallback: NotRequired[str]


class Evaluation(VocabularyScores, UnitAgreement):
    """``primitives evaluate --train A.csv --test B.csv``: training's figures and the scores."""

    n_train: int
    n_train_points: int
    n_units: int
    fit_seconds: float
    stream: bool


class Fold(Evaluation):
    """One fold of ``--cv``: the evaluation with the held-out ``group``."""

    group: str


class CrossValidation(TypedDict):
    """``primitives evaluate --cv A.csv``: the folds and each numeric key's mean over them."""

    folds: list[Fold]
    mean: dict[str, float | None]
    n_groups: int
    stream: bool
