"""Choosing what motions are compared by, rotations or positions, over the training groups (``--features auto``).

The candidates are the two representations of ``TrainerConfig.features``: per-bone rotations
(first: it wins a full tie) and joint positions on the canonical skeleton. They are scored as
``--clustering auto`` scores its candidates (:func:`~primitives.evaluation.selection.score_folds`:
leave one group out, ``accuracy_known`` streamed or segment ``accuracy``, the fewer units on
equal means): new performers are what positions are for, and a held-out group is a new
performer. Each candidate of a fold is trained as :func:`~primitives.training.trainer.train`
would (its units chosen by ``clustering`` of the settings, ``auto`` included), without
behaviors, which take no part in recognition. A representation that cannot describe the data
(positions of a motion the canonical skeleton cannot pose) is no candidate; where one
candidate is left, or the data give nothing to choose on, the choice falls back to the first
possible one and says why.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Literal

from primitives.data.motion import Motion
from primitives.errors import TrainingDataError
from primitives.evaluation.choice import choose
from primitives.evaluation.selection import ClusteringChoice, NoChoice, resolve_clustering, score_folds
from primitives.represent.pose import motion_layouts
from primitives.segment.spans import TrainingRange
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress, silent
from primitives.training.representation import substructures_of
from primitives.training.stages import train_fixed
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["CANDIDATES", "choose_features", "resolve_features", "train_resolved"]

Features = Literal["rotations", "positions"]
#: The representations ``auto`` chooses among, the default first (it wins ties of score and size).
CANDIDATES: tuple[Features, ...] = ("rotations", "positions")


def train_resolved(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings,
    progress: Progress | None = None,
) -> Vocabulary:
    """A vocabulary of ``config`` whose features are named, ``clustering: auto`` resolved first."""
    report = progress or silent
    if config.features == "auto":
        raise ValueError("features 'auto' is resolved before training (resolve_features)")
    selection = None
    if config.clustering == "auto" and config.units == "derived":
        choice: ClusteringChoice = resolve_clustering(motions, ranges, config, recognizer, report)
        config = config.model_copy(update={"clustering": choice.method, "label_split": choice.label_split})
        selection = choice.entry()
    return train_fixed(motions, ranges, config, recognizer, report, selection)


def possible(motions: Sequence[Motion], config: TrainerConfig) -> tuple[list[Features], list[str]]:
    """The candidates that can describe ``motions``, and why each other one cannot."""
    first = motions[0]
    groups = [s.bones for s in substructures_of(first, config)]
    able: list[Features] = []
    why: list[str] = []
    for name in CANDIDATES:
        try:
            motion_layouts(first, groups, name)
        except TrainingDataError as error:
            why.append(str(error))
            continue
        able.append(name)
    return able, why


def choose_features(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings | None = None,
    progress: Progress | None = None,
) -> tuple[Features, dict[str, float], dict[str, float], str, int]:
    """The representation of :data:`CANDIDATES` that recognizes held-out groups best.

    Returns
    -------
    chosen, scores, units, criterion, folds
        The best mean criterion (on equal means the fewer units, then the earlier candidate),
        each candidate's mean criterion and unit count, the criterion and the folds scored.

    Raises
    ------
    NoChoice
        Fewer than two candidates can describe the data, or :func:`score_folds` has nothing
        to score them on.
    """
    able, why = possible(motions, config)
    if len(able) < 2:
        raise NoChoice(f"features 'auto': only {able[0] if able else 'none'} can describe the data ({'; '.join(why)})")
    settings = recognizer or RecognizerSettings()

    def trained(train_motions: list[Motion], train_ranges: list[TrainingRange]) -> Iterator[tuple[str, Vocabulary]]:
        for name in able:
            each = config.model_copy(update={"features": name, "behavior_iterations": 0})
            yield name, train_resolved(train_motions, train_ranges, each, settings)

    per_fold, sizes, criterion = score_folds(
        motions, ranges, config.selection_folds, trained, list(able), "features 'auto'", progress, "name the features"
    )
    choice = choose(per_fold, {name: [float(n) for n in counts] for name, counts in sizes.items()})
    chosen = next(name for name in able if name == choice.chosen)
    return chosen, choice.means, choice.sizes, criterion, len(per_fold[able[0]])


def resolve_features(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings | None = None,
    progress: Progress | None = None,
) -> tuple[Features, str]:
    """:func:`choose_features`'s choice and a line saying how it was made (or why none was)."""
    try:
        chosen, scores, units, criterion, folds = choose_features(motions, ranges, config, recognizer, progress)
    except NoChoice as reason:
        able, _ = possible(motions, config)
        if not able:
            raise TrainingDataError(f"no features can describe the data: {reason}") from None
        return able[0], f"{able[0]} (auto could not choose: {reason})"
    shown = ", ".join(f"{name} {scores[name]:.3f} ({units[name]:.1f} units)" for name in scores)
    return chosen, f"{chosen} (auto: mean {criterion} over {folds} held-out folds: {shown})"
