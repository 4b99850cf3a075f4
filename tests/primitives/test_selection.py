"""Choosing the unit derivation by leave-one-group-out (``clustering: auto``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from primitives.data.synthetic import default_training_set, perform
from primitives.evaluation.contract import score_ranges
from primitives.evaluation.selection import (
    CANDIDATES,
    NoChoice,
    candidate_name,
    candidates,
    choose_clustering,
    take,
)
from primitives.segment.spans import TrainingRange
from primitives.training.trainer import TrainerConfig, train, train_candidates
from primitives.vocab.manifest import SelectionEntry
from primitives.vocab.vocabulary import Vocabulary


@pytest.fixture(scope="module")
def two_performances():  # type: ignore[no-untyped-def]
    """Two synthetic performances, each its own group (no group named)."""
    return default_training_set()


def test_candidates_trained_together_equal_each_trained_alone(two_performances) -> None:  # type: ignore[no-untyped-def]
    motions, ranges = two_performances
    config = TrainerConfig(behavior_iterations=0)
    together = train_candidates(motions, ranges, config, CANDIDATES)
    assert list(together) == list(CANDIDATES)
    for method, vocab in together.items():
        alone = train(motions, ranges, config.model_copy(update={"clustering": method}))
        assert vocab.manifest.clustering == alone.manifest.clustering
        assert np.array_equal(vocab.units, alone.units)
        assert vocab.manifest.unknown_distance == alone.manifest.unknown_distance
    with pytest.raises(ValueError, match="not 'auto'"):
        train_candidates(motions, ranges, config, ["auto"])
    # Named configurations: here the candidates merged across groups, each as trained alone.
    named = candidates(config.model_copy(update={"group_merge": 2.0}))
    merged = train_candidates(motions, ranges, config, named)
    assert list(merged) == list(named)
    for name, each in named.items():
        alone = train(motions, ranges, each)
        assert merged[name].manifest.clustering == alone.manifest.clustering
        assert np.array_equal(merged[name].units, alone.units)
    # A derivation and its +split twin share one derivation of the units; each as trained alone.
    twins = candidates(config)
    paired = train_candidates(motions, ranges, config, twins)
    for name, each in twins.items():
        alone = train(motions, ranges, each)
        assert paired[name].manifest.clustering == alone.manifest.clustering
        assert np.array_equal(paired[name].units, alone.units)
    # A candidate may not change the stages before the units: they are shared.
    other = candidates(config)["ward"].model_copy(update={"n_neighbors": 5})
    with pytest.raises(ValueError, match=r"differs from config before the units: \['n_neighbors'\]"):
        train_candidates(motions, ranges, config, {"other": other})
    # auto with merging asked for: both candidates merge, and so does the vocabulary it chose.
    vocab = train(motions, ranges, config.model_copy(update={"group_merge": 2.0}))
    assert vocab.manifest.training.group_merge == 2.0 and vocab.manifest.clustering.merges is not None
    selection = vocab.manifest.clustering.selection
    assert selection is not None and selection.units
    assert np.array_equal(vocab.units, merged[candidate_name(vocab.manifest.training)].units)


def test_auto_takes_the_candidate_that_recognizes_held_out_groups_best(  # type: ignore[no-untyped-def]
    two_performances, tmp_path: Path
) -> None:
    motions, ranges = two_performances
    vocab = train(motions, ranges, TrainerConfig(clustering="auto"))
    selection = vocab.manifest.clustering.selection
    assert selection is not None and selection.folds == 2 and selection.criterion == "accuracy"
    named = candidates(TrainerConfig())
    assert list(selection.scores) == list(selection.units) == list(named)
    # The best mean wins; among equal means the fewest units, then the paper's method.
    best = take(selection.scores, selection.units)
    assert candidate_name(vocab.manifest.training) == best
    assert vocab.manifest.clustering.method == vocab.manifest.training.clustering == named[best].clustering
    # Each score is the held-out group's accuracy, and each size its unit count, recomputed here
    # by hand for the two folds.
    for name, each in named.items():
        folds, sizes = [], []
        for held in (0, 1):
            keep = [TrainingRange(0, r.start, r.stop, r.label) for r in ranges if r.motion != held]
            test = [TrainingRange(0, r.start, r.stop, r.label) for r in ranges if r.motion == held]
            fold = train([motions[1 - held]], keep, each)
            folds.append(score_ranges(fold, [motions[held]], test)["accuracy"])
            sizes.append(fold.n_units)
        assert selection.scores[name] == pytest.approx(np.mean(folds))
        assert selection.units[name] == pytest.approx(np.mean(sizes))
    # The choice's units are those of training with the chosen settings directly.
    direct = train(
        motions, ranges, named[best].model_copy(update={"behavior_iterations": TrainerConfig().behavior_iterations})
    )
    assert np.array_equal(vocab.units, direct.units)
    loaded = Vocabulary.load(vocab.save(tmp_path / "auto.vocab"))
    assert loaded.manifest.clustering == vocab.manifest.clustering
    assert score_ranges(loaded, motions, ranges)["accuracy"] == score_ranges(vocab, motions, ranges)["accuracy"]


def test_auto_falls_back_to_the_paper_method_where_it_cannot_choose(two_performances) -> None:  # type: ignore[no-untyped-def]
    motions, ranges = two_performances
    one = [r for r in ranges if r.motion == 0]
    with pytest.raises(NoChoice, match="needs at least 2, found 1"):
        choose_clustering(motions[:1], one, TrainerConfig())
    # Labels the other group never has: no fold can be scored.
    renamed = [TrainingRange(r.motion, r.start, r.stop, f"{r.label}-{r.motion}") for r in ranges]
    with pytest.raises(NoChoice, match="share a label"):
        choose_clustering(motions, renamed, TrainerConfig())
    # auto is the default, so training goes on without labels: sweep-prune, and the reason kept.
    blank = [TrainingRange(r.motion, r.start, r.stop, None) for r in ranges]
    config = TrainerConfig(behavior_iterations=0)
    assert config.clustering == "auto"
    vocab = train(motions, blank, config)
    selection = vocab.manifest.clustering.selection
    assert vocab.manifest.clustering.method == vocab.manifest.training.clustering == CANDIDATES[0]
    assert selection is not None and selection.folds == 0 and not selection.scores
    assert selection.fallback is not None and "no training range has one" in selection.fallback
    direct = train(motions, blank, config.model_copy(update={"clustering": CANDIDATES[0]}))
    assert np.array_equal(vocab.units, direct.units)
    # A record is a choice or a fallback, never both.
    with pytest.raises(ValueError, match="not both"):
        SelectionEntry(folds=1, scores={"ward": 1.0}, criterion="accuracy", fallback="why")
    with pytest.raises(ValueError, match="not both"):
        SelectionEntry(folds=0)
    # Labelled units need no choice of derivation.
    labelled = train(motions, ranges, TrainerConfig(clustering="auto", units="labels", behavior_iterations=0))
    assert labelled.manifest.clustering.method == "labels" and labelled.manifest.clustering.selection is None
    # The units stage itself never sees 'auto'.
    from primitives.training.units import cluster

    with pytest.raises(ValueError, match="resolved by train"):
        cluster(None, None, TrainerConfig(clustering="auto"), lambda stage, fraction: None)  # type: ignore[arg-type]


def test_groups_not_motions_are_held_out() -> None:
    """Three motions of two named groups: two folds, not three."""
    motions = [perform(seed=s).motion for s in (0, 1, 2)]
    ranges = [
        TrainingRange(m, a, b, label, group="alice" if m < 2 else "bob")
        for m, s in enumerate((0, 1, 2))
        for a, b, label, _, _ in perform(seed=s).actions
    ]
    choice = choose_clustering(motions, ranges, TrainerConfig(segmentation="labels"))
    assert choice.folds == 2 and choice.method in CANDIDATES


def test_many_groups_are_held_out_a_few_folds_at_a_time() -> None:
    """Three motions, each its own group, with at most 2 folds: motions 0 and 2 are held out together."""
    motions = [perform(seed=s).motion for s in (0, 1, 2)]
    ranges = [
        TrainingRange(m, a, b, label) for m, s in enumerate((0, 1, 2)) for a, b, label, _, _ in perform(seed=s).actions
    ]
    config = TrainerConfig(segmentation="labels", behavior_iterations=0, selection_folds=2)
    choice = choose_clustering(motions, ranges, config)
    assert choice.folds == 2
    # Fold 0 holds out motions 0 and 2 together, fold 1 motion 1: each score is the mean of the two.
    one = [TrainingRange(0, r.start, r.stop, r.label) for r in ranges if r.motion == 1]
    two = [TrainingRange(0 if r.motion == 0 else 1, r.start, r.stop, r.label) for r in ranges if r.motion != 1]
    for name, each in candidates(config).items():
        out_02 = score_ranges(train([motions[1]], one, each), [motions[0], motions[2]], two)["accuracy"]
        out_1 = score_ranges(train([motions[0], motions[2]], two, each), [motions[1]], one)["accuracy"]
        assert choice.scores[name] == pytest.approx(np.mean([out_02, out_1]))


def test_equal_scores_go_to_the_fewest_units_then_the_first() -> None:
    scores = {"sweep-prune": 0.9, "ward": 0.8, "sweep-prune+merge": 0.9, "ward+merge": 0.85}
    units = {"sweep-prune": 20.0, "ward": 10.0, "sweep-prune+merge": 14.5, "ward+merge": 9.0}
    assert take(scores, units) == "sweep-prune+merge"
    # A better score wins whatever its size.
    assert take(scores | {"ward": 0.91}, units) == "ward"
    # A merge that joined nothing: the same score and size, so the derived units (first).
    assert take(scores, units | {"sweep-prune+merge": 20.0}) == "sweep-prune"
    with pytest.raises(ValueError, match="same candidates"):
        take(scores, {"ward": 1.0})
    with pytest.raises(ValueError, match="same candidates"):
        take({}, {})


def test_candidates_are_the_two_derivations_with_the_users_other_settings() -> None:
    # By default each derivation unsplit, then split by label (label_split: auto).
    default = candidates(TrainerConfig())
    assert list(default) == [*CANDIDATES, *(f"{method}+split" for method in CANDIDATES)]
    assert [(c.clustering, c.label_split, c.group_merge, c.behavior_iterations) for c in default.values()] == [
        ("sweep-prune", "off", None, 0),
        ("ward", "off", None, 0),
        ("sweep-prune", "on", None, 0),
        ("ward", "on", None, 0),
    ]
    # Merging, when asked for, applies to all.
    asked = candidates(TrainerConfig(group_merge=1.5, n_neighbors=5, label_split="off"))
    assert [(c.clustering, c.group_merge, c.n_neighbors) for c in asked.values()] == [
        ("sweep-prune", 1.5, 5),
        ("ward", 1.5, 5),
    ]
    # A record gives sizes only of the scored candidates.
    with pytest.raises(ValueError, match="without a score"):
        SelectionEntry(folds=1, scores={"ward": 1.0}, criterion="accuracy", units={"kmeans": 3.0})


def test_label_split_auto_tries_each_derivation_both_ways(two_performances) -> None:  # type: ignore[no-untyped-def]
    both = candidates(TrainerConfig(label_split="auto"))
    assert list(both) == ["sweep-prune", "ward", "sweep-prune+split", "ward+split"]
    assert [(c.clustering, c.label_split) for c in both.values()] == [
        ("sweep-prune", "off"),
        ("ward", "off"),
        ("sweep-prune", "on"),
        ("ward", "on"),
    ]
    # A named derivation is split only when asked.
    assert [(c.clustering, c.label_split) for c in candidates(TrainerConfig(clustering="ward")).values()] == [
        ("ward", "off")
    ]
    assert list(candidates(TrainerConfig(label_split="on"))) == ["sweep-prune+split", "ward+split"]
    motions, ranges = two_performances
    vocab = train(motions, ranges, TrainerConfig(label_split="auto", behavior_iterations=0))
    selection = vocab.manifest.clustering.selection
    assert selection is not None and list(selection.scores) == list(both)
    best = take(selection.scores, selection.units)
    assert choose_clustering(motions, ranges, TrainerConfig(label_split="auto", behavior_iterations=0)).name == best
    chosen = both[best]
    assert (vocab.manifest.training.clustering, vocab.manifest.training.label_split) == (
        chosen.clustering,
        chosen.label_split,
    )
    assert (vocab.manifest.clustering.k_split is not None) == (chosen.label_split == "on")
    direct = train(motions, ranges, chosen.model_copy(update={"behavior_iterations": 0}))
    assert np.array_equal(vocab.units, direct.units)
    # A named derivation trains as it did: unsplit.
    ward = train(motions, ranges, TrainerConfig(clustering="ward", behavior_iterations=0))
    assert ward.manifest.training.label_split == "off" and ward.manifest.clustering.selection is None
    # Without labels there is nothing to split by or choose on: unsplit, and the reason kept.
    blank = [TrainingRange(r.motion, r.start, r.stop, None) for r in ranges]
    plain = train(motions, blank, TrainerConfig(label_split="auto", behavior_iterations=0))
    assert plain.manifest.training.label_split == "off" and plain.manifest.clustering.selection is not None
    assert plain.manifest.clustering.selection.fallback is not None
