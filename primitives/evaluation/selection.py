"""Choosing the unit derivation by leave-one-group-out over the training data (``--clustering auto``).

The candidates (:func:`candidates`) are the two derivations that find their own unit count:
sweep-and-prune, the paper's method, and Ward agglomeration (each followed by the merge
across groups when ``group_merge`` is set); with ``label_split: auto`` each of them also split
by its members' labels (:mod:`primitives.units.splitting`), and a named derivation is then
chosen with or without the split the same way. For each group of the training ranges (actor,
subject, session; a motion without one is its own group, as for the unknown threshold), both
are trained on the other groups and score the held-out group's labelled ranges as
``primitives evaluate`` does: ``accuracy_known`` streamed frame by frame when the training
points are windows, else segment ``accuracy``. The candidate of the best mean wins. Among
candidates with the same mean the one with the fewest units (mean over the folds) wins, then
sweep-and-prune: where held-out recognition cannot tell two vocabularies apart, the smaller
is taken. With more groups than ``TrainerConfig.selection_folds`` (say, every clip its own
group), every k-th group in order of appearance is held out together, so the cost stays that
of a few folds.

``auto`` is the default, so it must train on any data: where there is nothing to choose on
(no labels, one group, no held-out label the others know), :func:`resolve_clustering` takes
sweep-and-prune and records why (:class:`NoChoice`). The candidates share the stages before the units
(:func:`~primitives.training.stages.train_candidates`) and train without behaviors, which
take no part in recognition.

The labels score the candidates; they do not take part in deriving the units of either. This
is the inner loop of ``bench/units_choice.py --candidates sweep-prune ward``, so
``primitives evaluate --cv ... --clustering auto`` is nested cross-validation.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from primitives.data.loading import select_ranges
from primitives.data.motion import Motion
from primitives.evaluation.choice import choose, take
from primitives.evaluation.report import RangeScores
from primitives.evaluation.scoring import score_ranges_each
from primitives.segment.spans import TrainingRange
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress, silent
from primitives.training.segmentation import motion_groups
from primitives.training.stages import iter_candidates
from primitives.training.units import fixed_split
from primitives.vocab.manifest import RecognizerSettings, SelectionEntry
from primitives.vocab.vocabulary import Vocabulary

__all__ = [
    "CANDIDATES",
    "ClusteringChoice",
    "NoChoice",
    "candidate_name",
    "candidates",
    "choose_clustering",
    "recognition",
    "resolve_clustering",
    "score_folds",
    "take",
]

#: The unit derivations ``auto`` chooses among, the default first (it wins ties of score and size).
CANDIDATES: tuple[str, ...] = ("sweep-prune", "ward")


def candidates(config: TrainerConfig) -> dict[str, TrainerConfig]:
    """The candidates of ``auto`` for ``config``, by name, in order (the earlier wins a full tie),
    with ``config``'s other settings (``group_merge`` included) and no behaviors.

    With ``clustering: auto`` each of :data:`CANDIDATES`, else ``config``'s method; with
    ``label_split: auto`` as well, each of them unsplit first, then split (named
    ``<method>+split``; a named method is split only with ``label_split: on``).
    """
    methods = CANDIDATES if config.clustering == "auto" else (config.clustering,)
    both = config.label_split == "auto" and config.clustering == "auto"
    splits = ("off", "on") if both else (fixed_split(config).label_split,)
    named = [
        config.model_copy(update={"clustering": method, "label_split": split, "behavior_iterations": 0})
        for split in splits
        for method in methods
    ]
    return {candidate_name(each): each for each in named}


def candidate_name(config: TrainerConfig) -> str:
    """A candidate's name in the choice's scores: its method, ``+split`` where its units are split by label."""
    return _named(config.clustering, config.label_split)


def _named(method: str, label_split: str) -> str:
    return method + ("+split" if label_split == "on" else "")


class NoChoice(ValueError):
    """The training data give the candidates nothing to be scored on."""


@dataclass(frozen=True)
class ClusteringChoice:
    """What :func:`choose_clustering` found.

    Attributes
    ----------
    method : str
        The chosen value of ``TrainerConfig.clustering``.
    scores : dict of str to float
        Each candidate's mean criterion over the folds (empty after a fallback).
    criterion : {"accuracy_known", "accuracy"} or None
    folds : int
        Folds held out in turn and scored (those with labelled ranges the training part knows).
    fallback : str or None
        Why nothing was chosen and the first candidate was taken.
    units : dict of str to float
        Each candidate's mean unit count over the folds (empty after a fallback).
    label_split : {"off", "on"}
        The chosen value of ``TrainerConfig.label_split``.
    """

    method: str
    scores: dict[str, float]
    criterion: str | None
    folds: int
    fallback: str | None = None
    units: dict[str, float] = field(default_factory=dict)
    label_split: str = "off"

    @property
    def name(self) -> str:
        """The chosen candidate's name in ``scores`` (:func:`candidate_name`)."""
        return _named(self.method, self.label_split)

    def entry(self) -> SelectionEntry:
        """The choice as the vocabulary records it."""
        return SelectionEntry.model_validate(
            {
                "criterion": self.criterion,
                "folds": self.folds,
                "scores": self.scores,
                "units": self.units,
                "fallback": self.fallback,
            }
        )


def recognition(scored: RangeScores, stream: bool) -> tuple[str, float | None]:
    """The criterion of the unit and feature choices: ``accuracy_known`` streamed, else ``accuracy``."""
    return ("accuracy_known", scored.get("accuracy_known")) if stream else ("accuracy", scored["accuracy"])


def score_folds(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    max_folds: int,
    trained: Callable[[list[Motion], list[TrainingRange]], Iterable[tuple[str, Vocabulary]]],
    names: list[str],
    what: str,
    progress: Progress | None = None,
    instead: str = "name the setting",
    criterion_of: Callable[[RangeScores, bool], tuple[str, float | None]] | None = None,
    together: bool = False,
) -> tuple[dict[str, list[float]], dict[str, list[int]], str]:
    """Each candidate's held-out score per fold, its unit count per fold, and the criterion.

    The folds hold out one group at a time (at most ``max_folds``: every k-th group together);
    ``trained(train_motions, train_ranges)`` gives the candidates' vocabularies of a fold's
    training part (one at a time), each scored on the held-out group's labelled ranges:
    ``accuracy_known`` streamed where its training points are windows, else ``accuracy``
    (:func:`recognition`), or ``criterion_of(scores, streamed)``'s name and value. With
    ``together``, a fold's consecutive candidates that differ in their decoder settings only are
    held and scored at once (:func:`~primitives.evaluation.scoring.score_ranges_each`).

    Raises
    ------
    NoChoice
        No labels, fewer than 2 groups, or no held-out group with a label the others know;
        the message begins with ``what`` (the setting being chosen) and, for too few groups,
        ends with what to do ``instead``.
    """
    report = progress or silent
    ranges = list(ranges)
    if not any(r.label is not None for r in ranges):
        raise NoChoice(f"{what} scores the candidates on the training labels: no training range has one")
    of_motion = motion_groups(ranges, len(motions))
    group_of = np.array([of_motion[r.motion] for r in ranges])
    groups = list(dict.fromkeys(group_of.tolist()))
    if len(groups) < 2:
        raise NoChoice(
            f"{what} holds out one group at a time and needs at least 2, found {len(groups)} "
            f"(name groups with a 'group' column or --group-by, or {instead})"
        )
    per_fold: dict[str, list[float]] = {name: [] for name in names}
    sizes: dict[str, list[int]] = {name: [] for name in names}
    criterion = "accuracy"
    n_folds = min(len(groups), max_folds)
    fold_of_group = {group: i % n_folds for i, group in enumerate(groups)}
    fold_of = np.array([fold_of_group[g] for g in group_of.tolist()])
    for fold in range(n_folds):
        report("select", fold / n_folds)
        train_motions, train_ranges = select_ranges(motions, ranges, np.flatnonzero(fold_of != fold).tolist())
        held = (fold_of == fold) & np.array([r.label is not None for r in ranges])
        test_motions, test_ranges = select_ranges(motions, ranges, np.flatnonzero(held).tolist())
        known = {r.label for r in train_ranges if r.label is not None}
        if not test_ranges or not known & {r.label for r in test_ranges}:
            continue
        # One vocabulary at a time, each dropped once it is scored; with ``together``, a fold's
        # vocabularies that differ in their decoders only are scored at once (each window described once).
        named = trained(train_motions, train_ranges)
        for batch in _decoder_batches(named) if together else ([one] for one in named):
            vocabs = [vocab for _, vocab in batch]
            stream = vocabs[0].manifest.segmentation == "windows"
            scores = score_ranges_each(vocabs, test_motions, test_ranges, stream)
            for (name, vocab), scored in zip(batch, scores, strict=True):
                criterion, value = (criterion_of or recognition)(scored, stream)
                # None: no held-out frame of a label the training part knows (the same for every candidate).
                if value is not None:
                    per_fold[name].append(value)
                    sizes[name].append(vocab.n_units)
    report("select", 1.0)
    if not per_fold[names[0]]:
        raise NoChoice(
            f"{what} found no group whose labelled ranges share a label with the other groups: "
            "nothing to score the candidates on"
        )
    return per_fold, sizes, criterion


def _decoder_batches(named: Iterable[tuple[str, Vocabulary]]) -> Iterator[list[tuple[str, Vocabulary]]]:
    """``named`` in runs of consecutive vocabularies that differ in their decoder settings only."""
    batch: list[tuple[str, Vocabulary]] = []
    for name, vocab in named:
        if batch and not batch[0][1].decoder_only_differs(vocab):
            yield batch
            batch = []
        batch.append((name, vocab))
    if batch:
        yield batch


def resolve_clustering(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings | None = None,
    progress: Progress | None = None,
) -> ClusteringChoice:
    """:func:`choose_clustering`, or the first candidate with the reason when the data allow no choice."""
    try:
        return choose_clustering(motions, ranges, config, recognizer, progress)
    except NoChoice as reason:
        first = next(iter(candidates(config).values()))
        return ClusteringChoice(first.clustering, {}, None, 0, str(reason), label_split=first.label_split)


def choose_clustering(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings | None = None,
    progress: Progress | None = None,
) -> ClusteringChoice:
    """The candidate of :func:`candidates` that recognizes held-out groups best.

    Parameters
    ----------
    motions, ranges
        The training data, as for :func:`~primitives.training.trainer.train`.
    config : TrainerConfig
        Every other setting (``clustering`` is ignored; ``n_clusters``, when given, fixes
        Ward's count; ``group_merge``, when given, merges both candidates' units).
    recognizer : RecognizerSettings, optional
        How the candidates decide (the decoder); default: the default settings.
    progress : callable(stage, fraction), optional
        Called as ``("select", fraction)``.

    Returns
    -------
    ClusteringChoice
        The best mean criterion; among equal means the fewest units, then the earlier candidate.

    Raises
    ------
    NoChoice
        No training range has a label, the ranges form fewer than 2 groups, or no held-out
        group has a labelled range of a label the others have.
    """
    configs = candidates(config)
    per_fold, sizes, criterion = score_folds(
        motions,
        ranges,
        config.selection_folds,
        lambda train_motions, train_ranges: iter_candidates(train_motions, train_ranges, config, configs, recognizer),
        list(configs),
        "clustering 'auto'",
        progress,
        "choose sweep-prune or ward",
    )
    folds = len(per_fold[next(iter(configs))])
    choice = choose(per_fold, {name: [float(n) for n in counts] for name, counts in sizes.items()})
    chosen = configs[choice.chosen]
    return ClusteringChoice(
        chosen.clustering, choice.means, criterion, folds, units=choice.sizes, label_split=chosen.label_split
    )
