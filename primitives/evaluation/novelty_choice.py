"""Choosing what makes a window unknown, its distance or its relative novelty (``--novelty auto``).

The candidates are the two rules of ``TrainerConfig.novelty``: the distance to the training
points (first: it wins a full tie) and the relative novelty
(:mod:`primitives.recognize.novelty`). The rule changes only the calibration, so each fold
trains one vocabulary of the settings as resolved for all the training data (the features
and the unit derivation already chosen), with the thresholds of both rules, and scores it
under each (:func:`~primitives.evaluation.selection.score_folds`: leave one group out,
``accuracy_known`` streamed or segment ``accuracy``, where a known window called ``unknown``
counts as wrong). A held-out group is a new performer, which is what the relative rule is
for. Where the data give nothing to choose on, the distance rule is kept and the reason
recorded (``Manifest.novelty_reason``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import replace
from typing import Literal

from primitives.data.motion import Motion
from primitives.evaluation.choice import choose
from primitives.evaluation.selection import NoChoice, score_folds
from primitives.segment.spans import TrainingRange
from primitives.training.progress import Progress, silent
from primitives.training.stages import train_fixed
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["CANDIDATES", "resolve_novelty", "with_novelty"]

Novelty = Literal["distance", "relative"]
#: The rules ``auto`` chooses between, the default first.
CANDIDATES: tuple[Novelty, ...] = ("distance", "relative")


def with_novelty(vocab: Vocabulary, novelty: Novelty) -> Vocabulary:
    """``vocab`` deciding ``unknown`` by ``novelty``: the relative thresholds kept or dropped,
    its training settings saying which. A vocabulary trained without the relative
    thresholds cannot take the relative rule (``ValueError``)."""
    manifest = vocab.manifest
    update: dict[str, object] = {"training": manifest.training.model_copy(update={"novelty": novelty})}
    if novelty == "distance":
        update |= {"relative_unknown": None, "stream_relative_unknown": None}
    elif manifest.relative_unknown is None and manifest.stream_relative_unknown is None:
        raise ValueError("the vocabulary was trained without the relative novelty's thresholds (novelty 'relative')")
    return replace(vocab, manifest=manifest.model_copy(update=update))


def resolve_novelty(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    vocab: Vocabulary,
    progress: Progress | None = None,
) -> Vocabulary:
    """``vocab`` (trained with ``novelty: relative``) with the rule of the best held-out
    criterion, and ``novelty_reason`` saying how it was chosen or why it could not be."""
    config = vocab.manifest.training.model_copy(update={"behavior_iterations": 0, "novelty": "relative"})
    names: list[str] = list(CANDIDATES)

    def trained(train_motions: list[Motion], train_ranges: list[TrainingRange]) -> Iterator[tuple[str, Vocabulary]]:
        fold = train_fixed(train_motions, train_ranges, config, vocab.recognizer, silent)
        for name in CANDIDATES:
            yield name, with_novelty(fold, name)

    try:
        per_fold, _, criterion = score_folds(
            motions, ranges, config.selection_folds, trained, names, "novelty 'auto'", progress, "name the novelty"
        )
    except NoChoice as nothing:
        chosen, reason = CANDIDATES[0], f"{CANDIDATES[0]} (auto could not choose: {nothing})"
    else:
        choice = choose(per_fold)
        chosen = next(name for name in CANDIDATES if name == choice.chosen)
        shown = ", ".join(f"{name} {value:.3f}" for name, value in choice.means.items())
        folds = len(per_fold[names[0]])
        reason = f"{chosen} (auto: mean {criterion} over {folds} held-out folds: {shown})"
    out = with_novelty(vocab, chosen)
    return replace(out, manifest=out.manifest.model_copy(update={"novelty_reason": reason[:1000]}))
