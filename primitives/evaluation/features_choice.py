"""Choosing what motions are compared by, rotations or positions, over the training groups (``--features auto``).

The candidates are the two representations of ``TrainerConfig.features``: per-bone rotations
(first: it wins a full tie) and joint positions (:mod:`primitives.represent.pose`). They are
scored as ``--clustering auto`` scores its candidates
(:func:`~primitives.evaluation.selection.score_folds`: leave one group out, ``accuracy_known``
streamed or segment ``accuracy``, the fewer units on equal means): new performers are what
positions are for, and a held-out group is a new performer. With ``clustering: auto`` the unit
derivation is chosen together with the features, flat: every representation with every
derivation ``auto`` has (:func:`~primitives.evaluation.selection.candidates`) on the same folds,
each representation's derivations of a fold sharing one embedding, so the choice costs about one
unit selection per representation (choosing the derivation inside each fold again, nested, cost
three to six times as much). A named derivation is scored as named. The candidates train
without behaviors, which take no part in recognition. A representation that cannot describe the
data (positions of a motion no skeleton can pose) is no candidate; where one candidate is left,
or the data give nothing to choose on, the choice falls back to the first possible one and says
why.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal

from primitives.data.motion import Motion
from primitives.errors import TrainingDataError
from primitives.evaluation.choice import choose
from primitives.evaluation.selection import ClusteringChoice, NoChoice, candidates, resolve_clustering, score_folds
from primitives.represent.pose import motion_layouts
from primitives.segment.spans import TrainingRange
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress, silent
from primitives.training.representation import substructures_of
from primitives.training.stages import iter_candidates, train_fixed
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["CANDIDATES", "FeaturesChoice", "choose_features", "resolve_features", "train_resolved"]

Features = Literal["rotations", "positions"]
#: The representations ``auto`` chooses among, the default first (it wins ties of score and size).
CANDIDATES: tuple[Features, ...] = ("rotations", "positions")


def train_resolved(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings,
    progress: Progress | None = None,
    clustering: ClusteringChoice | None = None,
) -> Vocabulary:
    """A vocabulary of ``config`` whose features are named, ``clustering: auto`` resolved first
    (or taken from ``clustering``, a choice already made on the same data)."""
    report = progress or silent
    if config.features == "auto":
        raise ValueError("features 'auto' is resolved before training (resolve_features)")
    selection = None
    if config.clustering == "auto" and config.units == "derived":
        choice = clustering or resolve_clustering(motions, ranges, config, recognizer, report)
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


@dataclass(frozen=True)
class FeaturesChoice:
    """What :func:`choose_features` found.

    Attributes
    ----------
    features : {"rotations", "positions"}
    scores, units : dict of str to float
        Each representation's mean criterion over the folds and mean unit count (with
        ``clustering: auto``: those of its best unit derivation).
    criterion : str
    folds : int
    clustering : ClusteringChoice or None
        With ``clustering: auto``: the unit derivation chosen with the features, on the same
        folds, and the chosen features' candidates' scores.
    """

    features: Features
    scores: dict[str, float]
    units: dict[str, float]
    criterion: str
    folds: int
    clustering: ClusteringChoice | None = None


def _candidates(config: TrainerConfig, able: Sequence[Features]) -> dict[Features, dict[str, TrainerConfig]]:
    """Each representation's unit derivations ``config`` chooses among, by candidate name
    (rotations first: they win full ties); with units by label, the one ``"labels"``."""
    out: dict[Features, dict[str, TrainerConfig]] = {}
    for name in able:
        each = config.model_copy(update={"features": name, "behavior_iterations": 0})
        out[name] = candidates(each) if config.units == "derived" else {"labels": each}
    return out


def choose_features(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings | None = None,
    progress: Progress | None = None,
) -> FeaturesChoice:
    """The representation of :data:`CANDIDATES`, and its unit derivation, that recognize
    held-out groups best.

    Every representation with every candidate of ``clustering`` (all of ``auto``'s, or the one
    named) is scored on the same folds, each representation's derivations sharing one
    embedding per fold (:func:`~primitives.training.stages.iter_candidates`), so choosing both
    costs one selection of the units per representation, not one per fold and representation.

    Returns
    -------
    FeaturesChoice
        The best mean criterion (on equal means the fewer units, then the earlier candidate).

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
    by_features = _candidates(config, able)

    def trained(train_motions: list[Motion], train_ranges: list[TrainingRange]) -> Iterator[tuple[str, Vocabulary]]:
        for name, mine in by_features.items():
            base = next(iter(mine.values()))
            if config.units != "derived":  # units by label: nothing to derive, one vocabulary
                yield f"{name}/labels", train_fixed(train_motions, train_ranges, base, settings)
                continue
            for candidate, vocab in iter_candidates(train_motions, train_ranges, base, mine, settings):
                yield f"{name}/{candidate}", vocab

    names = [f"{name}/{candidate}" for name, mine in by_features.items() for candidate in mine]
    what, instead = "features 'auto'", "name the features"
    per_fold, sizes, criterion = score_folds(
        motions, ranges, config.selection_folds, trained, names, what, progress, instead
    )
    choice = choose(per_fold, {name: [float(n) for n in counts] for name, counts in sizes.items()})
    features, derivation = next((n, c) for n in able for c in by_features[n] if choice.chosen == f"{n}/{c}")

    def of(name: Features, values: dict[str, float]) -> dict[str, float]:
        """``values`` of ``name``'s derivations, by derivation."""
        return {candidate: values[f"{name}/{candidate}"] for candidate in by_features[name]}

    best = {name: max(by_features[name], key=lambda c: choice.means[f"{name}/{c}"]) for name in able}
    folds = len(per_fold[names[0]])
    clustering = None
    if config.clustering == "auto" and config.units == "derived":
        chosen = by_features[features][derivation]
        clustering = ClusteringChoice(
            chosen.clustering, of(features, choice.means), criterion, folds, units=of(features, choice.sizes),
            label_split=chosen.label_split,
        )  # fmt: skip
    return FeaturesChoice(
        features,
        {name: choice.means[f"{name}/{best[name]}"] for name in able},
        {name: choice.sizes[f"{name}/{best[name]}"] for name in able},
        criterion,
        folds,
        clustering,
    )


def resolve_features(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings | None = None,
    progress: Progress | None = None,
) -> tuple[Features, str, ClusteringChoice | None]:
    """:func:`choose_features`'s choice, a line saying how it was made (or why none was), and
    the unit derivation chosen with it (None: choose it afterwards)."""
    try:
        found = choose_features(motions, ranges, config, recognizer, progress)
    except NoChoice as reason:
        able, _ = possible(motions, config)
        if not able:
            raise TrainingDataError(f"no features can describe the data: {reason}") from None
        return able[0], f"{able[0]} (auto could not choose: {reason})", None
    shown = ", ".join(f"{name} {found.scores[name]:.3f} ({found.units[name]:.1f} units)" for name in found.scores)
    where = f", with {found.clustering.name} units" if found.clustering is not None else ""
    line = f"{found.features} (auto: mean {found.criterion} over {found.folds} held-out folds{where}: {shown})"
    return found.features, line, found.clustering
