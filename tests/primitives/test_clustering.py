"""Sweep-and-prune box clustering and the comparison k-means."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.evaluation.metrics import adjusted_rand_index, normalized_mutual_information
from primitives.units.clustering import box_overlap_pairs, kmeans, silhouette, sweep_and_prune_clusters


def blobs(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = np.array([[0, 0, 0], [5, 0, 0], [0, 5, 0], [0, 0, 5.0]])
    labels = np.repeat(np.arange(4), 60)
    return centres[labels] + rng.normal(scale=0.3, size=(240, 3)), labels


def test_sweep_and_prune_pairs_equal_brute_force() -> None:
    y = np.random.default_rng(1).uniform(size=(300, 3))
    i, j = box_overlap_pairs(y, 0.05)
    brute = {(a, b) for a in range(300) for b in range(a + 1, 300) if np.all(np.abs(y[a] - y[b]) <= 0.1)}
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == brute


@pytest.mark.parametrize("seed", range(6))
def test_one_spanning_tree_gives_the_sweeps_partition_at_every_radius(seed: int) -> None:
    from primitives.units.clustering import _candidate_radii, _Overlaps, _partition

    rng = np.random.default_rng(seed)
    n, d = int(rng.integers(5, 400)), int(rng.integers(1, 6))
    centres = rng.normal(size=(int(rng.integers(1, 6)), d)) * 5
    y = centres[rng.integers(len(centres), size=n)] + rng.normal(size=(n, d))
    y[: n // 4] = y[0]  # duplicate points: zero distances
    min_core, min_size = int(rng.integers(1, 12)), int(rng.integers(2, 20))
    tree = _Overlaps(y, min_core)
    radii = _candidate_radii(y, 30)
    for radius in np.concatenate([radii, rng.permutation(radii)]):  # in order, then in any order
        assert np.array_equal(tree.partition(radius, min_size), _partition(y, radius, min_core, min_size))


def test_separated_blobs_are_found_without_being_told_how_many() -> None:
    y, labels = blobs()
    result = sweep_and_prune_clusters(y)
    assert result.n_units == 4
    assert adjusted_rand_index(labels, result.labels) == pytest.approx(1.0)


def test_a_thin_bridge_does_not_chain_two_units() -> None:
    y, labels = blobs()
    bridge = np.c_[np.linspace(0.5, 4.5, 25), np.zeros(25), np.zeros(25)]  # a trail of transitions
    for split in (None, 0.25):
        result = sweep_and_prune_clusters(np.r_[y, bridge], min_core=4, split_silhouette=split)
        units = result.labels[: len(labels)]
        # No unit holds a real share of two blobs.
        for unit in range(result.n_units):
            counts = np.bincount(labels[units == unit], minlength=4)
            assert np.sort(counts)[-2] <= 3
    # Plain box overlap (every point a core) chains the bridged blobs into one unit.
    chained = sweep_and_prune_clusters(np.r_[y, bridge], radius=0.35, min_core=1, split_silhouette=None)
    assert len(np.unique(chained.labels[: len(labels)][labels < 2])) == 1


def test_kmeans_and_metrics() -> None:
    y, labels = blobs(2)
    found = kmeans(y, 4)
    assert adjusted_rand_index(labels, found) == pytest.approx(1.0)
    assert normalized_mutual_information(labels, found) == pytest.approx(1.0)
    assert abs(adjusted_rand_index(labels, np.random.default_rng(0).integers(0, 4, len(labels)))) < 0.05
    assert silhouette(y, labels) > 0.8


def test_scikit_learn_agrees_on_the_metrics() -> None:
    metrics = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(3)
    a, b = rng.integers(0, 5, 200), rng.integers(0, 4, 200)
    y = rng.normal(size=(200, 2))
    assert adjusted_rand_index(a, b) == pytest.approx(metrics.adjusted_rand_score(a, b))
    assert normalized_mutual_information(a, b) == pytest.approx(metrics.normalized_mutual_info_score(a, b))
    assert silhouette(y, b) == pytest.approx(metrics.silhouette_score(y, b))


def test_validation() -> None:
    with pytest.raises(ValueError, match="radius must be >= 0"):
        box_overlap_pairs(np.zeros((3, 2)), -1.0)
    with pytest.raises(ValueError, match=r"k must be in \[1, 3\], got 5"):
        kmeans(np.zeros((3, 2)), 5)
