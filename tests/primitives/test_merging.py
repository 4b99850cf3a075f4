"""Merging units that split one action by performer (``primitives/units/merging.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.data.synthetic import perform
from primitives.evaluation.metrics import adjusted_rand_index
from primitives.training.trainer import TrainerConfig, train
from primitives.units.merging import merge_across_groups


def two_performers() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Actions A and B, each done by performers 0 and 1 with a style offset: four tight units."""
    rng = np.random.default_rng(0)
    centres = {(0, 0): (0.0, 0.0), (0, 1): (1.0, 0.0), (1, 0): (0.0, 10.0), (1, 1): (1.0, 10.0)}
    points, units, groups, actions = [], [], [], []
    for unit, ((action, performer), centre) in enumerate(centres.items()):
        points.append(rng.normal(centre, 0.2, size=(30, 2)))
        units += [unit] * 30
        groups += [f"performer-{performer}"] * 30
        actions += [action] * 30
    return np.vstack(points), np.array(units), np.array(groups), np.array(actions)


def test_one_action_split_by_performer_is_joined_and_two_actions_of_one_performer_are_not() -> None:
    points, units, groups, actions = two_performers()
    merged, merges = merge_across_groups(points, units, groups, ratio=3.0)
    assert merges == 2 and len(np.unique(merged)) == 2
    # Each merged unit is one action, with both performers in it.
    for unit in np.unique(merged):
        assert len(np.unique(actions[merged == unit])) == 1
        assert len(np.unique(groups[merged == unit])) == 2
    # Too far apart for the ratio: nothing merges, and the units come back as they were.
    same, none = merge_across_groups(points, units, groups, ratio=0.5)
    assert none == 0 and np.array_equal(same, units)
    # One performer only: no two units have different groups.
    alone, zero = merge_across_groups(points, units, np.zeros(len(units)), ratio=100.0)
    assert zero == 0 and np.array_equal(alone, units)


def test_a_unit_of_both_performers_is_not_merged() -> None:
    points, units, groups, _ = two_performers()
    # A and B of performer 0 relabelled as one performer 1 point each: still apart enough (0.9).
    mixed = groups.copy()
    mixed[0], mixed[60] = "performer-1", "performer-1"
    assert merge_across_groups(points, units, mixed, ratio=3.0)[1] == 2
    # Half of each of the two A units from the other performer: their groups overlap, no merge.
    half = groups.copy()
    half[:15], half[30:45] = "performer-1", "performer-0"
    merged, merges = merge_across_groups(points, units, half, ratio=3.0)
    assert merges == 1 and len(np.unique(merged[:60])) == 2


def test_bad_arguments_are_named() -> None:
    points, units, groups, _ = two_performers()
    with pytest.raises(ValueError, match=r"points must be \(n, d\)"):
        merge_across_groups(points[:5], units, groups, ratio=1.0)
    with pytest.raises(ValueError, match="non-negative"):
        merge_across_groups(points, units - 1, groups, ratio=1.0)
    with pytest.raises(ValueError, match="ratio must be > 0"):
        merge_across_groups(points, units, groups, ratio=0.0)
    with pytest.raises(ValueError, match=r"share must be in \(0, 1\]"):
        merge_across_groups(points, units, groups, ratio=1.0, share=0.0)


def test_training_merges_units_across_performers_and_says_how_many() -> None:
    """Two actors whose posture offsets split their actions into units of their own."""
    import dataclasses

    rng = np.random.default_rng(0)
    n_channels = perform(seed=0).motion.values.shape[1]
    motions, ranges = [], []
    for a, actor in enumerate("ab"):
        p = perform(seed=a)
        offset = rng.normal(scale=20.0, size=n_channels)  # degrees, this actor's posture
        motions.append(dataclasses.replace(p.motion, values=p.motion.values + offset, name=actor))
        ranges += [dataclasses.replace(r, group=actor) for r in p.ranges(a)]
    config = TrainerConfig(clustering="ward", behavior_iterations=0)
    plain = train(motions, ranges, config)
    merged = train(motions, ranges, config.model_copy(update={"group_merge": 3.0}))
    merges = merged.manifest.clustering.merges
    assert plain.manifest.clustering.merges is None and merges is not None and merges > 0
    assert merged.n_units == plain.n_units - merges
    # Merging only joins units: each unmerged unit lies within one merged unit.
    for unit in range(plain.n_units):
        assert len(np.unique(merged.units[plain.units == unit])) == 1
    # And the units agree with the actions better (ARI), for the same embedding.
    truth = plain.points.labels
    assert adjusted_rand_index(truth, merged.units) > adjusted_rand_index(truth, plain.units)
