"""Splitting derived units by their members' labels (``primitives/units/splitting.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.data.synthetic import perform
from primitives.training.trainer import TrainerConfig, train
from primitives.units.splitting import split_by_label


def mixed_units() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two units: unit 0 holds 20 points of label 0 and 8 of label 1, unit 1 holds 20 of label 1
    and 1 stray of label 0 (placed near unit 0), and 5 unlabelled points of unit 1."""
    rng = np.random.default_rng(0)
    centres = [((0, 0), 20), ((1, 0), 8), ((5, 5), 20), ((0.2, 0), 1), ((5, 5), 5)]
    points = np.vstack([rng.normal(centre, 0.1, (count, 2)) for centre, count in centres])
    units = np.array([0] * 28 + [1] * 20 + [1] + [1] * 5)
    labels = np.array([0] * 20 + [1] * 8 + [1] * 20 + [0] + [-1] * 5)
    return points, units, labels


def test_every_split_unit_is_pure_and_small_parts_join_their_label() -> None:
    points, units, labels = mixed_units()
    split = split_by_label(points, units, labels, min_size=5)
    # Unit 0's label-1 part (8 points) becomes a unit; unit 1's stray label-0 point (below 5)
    # joins the nearest unit of label 0, and the unlabelled points stay with their unit's majority.
    assert len(np.unique(split)) == 3
    for unit in np.unique(split):
        assert len(np.unique(labels[(split == unit) & (labels >= 0)])) == 1
    assert split[48] == split[0]
    assert len(np.unique(split[np.r_[28:48, 49:54]])) == 1
    # Ids by decreasing size.
    sizes = np.bincount(split)
    assert list(sizes) == sorted(sizes, reverse=True)
    # A part smaller than min_size whose label has no bigger part stays a unit of its own.
    alone = split_by_label(points, units, labels, min_size=10)
    assert len(np.unique(alone)) == 2 and split[48] == split[0]
    assert alone[20] != alone[0] and alone[20] == alone[30]
    # Pure units come back as they were (renumbered by size only: label 1's is the larger).
    pure = np.where(labels == 0, 0, 1)
    assert np.array_equal(split_by_label(points, pure, labels, 5), 1 - pure)


def test_bad_arguments_are_named() -> None:
    points, units, labels = mixed_units()
    with pytest.raises(ValueError, match="must have n=54 rows"):
        split_by_label(points[:5], units, labels, 5)
    with pytest.raises(ValueError, match="non-negative"):
        split_by_label(points, units - 1, labels, 5)
    with pytest.raises(ValueError, match="min_size must be at least 1"):
        split_by_label(points, units, labels, 0)


def test_the_trainer_splits_impure_units_and_records_it() -> None:
    performance = perform(seed=0)
    config = TrainerConfig(segmentation="labels", clustering="ward", n_clusters=3)
    merged = train([performance.motion], performance.ranges(), config)
    assert any(u.purity is not None and u.purity < 1.0 for u in merged.manifest.units)
    split = train([performance.motion], performance.ranges(), config.model_copy(update={"label_split": "on"}))
    assert all(u.purity == 1.0 for u in split.manifest.units)
    assert split.manifest.clustering.k_split == split.n_units > merged.n_units
    # The units only split: two points of one split unit were in one derived unit.
    for unit in range(split.n_units):
        assert len(np.unique(merged.units[split.units == unit])) == 1
