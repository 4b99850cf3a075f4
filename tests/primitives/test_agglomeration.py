"""Ward agglomeration with the unit count chosen by silhouette."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.evaluation.metrics import adjusted_rand_index
from primitives.units.agglomeration import MAX_POINTS, ward_clusters


def blobs(sizes: tuple[int, ...], seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = 6.0 * np.eye(len(sizes), 3) if len(sizes) <= 3 else 6.0 * rng.normal(size=(len(sizes), 3))
    labels = np.repeat(np.arange(len(sizes)), sizes)
    return centres[labels] + rng.normal(scale=0.3, size=(len(labels), 3)), labels


@pytest.mark.parametrize("seed", range(3))
def test_the_count_of_best_silhouette_finds_the_groups(seed: int) -> None:
    y, truth = blobs((50, 30, 20), seed)
    found = ward_clusters(y)
    assert found.k == 3
    assert adjusted_rand_index(truth, found.labels) == 1.0
    # Ids by decreasing size.
    assert list(np.bincount(found.labels)) == [50, 30, 20]
    assert 0.5 < found.silhouette <= 1.0


def test_a_count_given_is_the_count_found() -> None:
    y, _ = blobs((50, 30, 20))
    for k in (1, 2, 5):
        found = ward_clusters(y, k=k)
        assert found.k == k and len(np.unique(found.labels)) == k


def test_a_group_below_min_size_joins_the_nearest_unit() -> None:
    y, truth = blobs((40, 40, 40))
    # One outlier beside the first group, far from all: alone it is a unit of its own.
    far = np.vstack([y, y[truth == 0].mean(axis=0) + np.array([0.0, 0.0, -30.0])])
    alone = ward_clusters(far, min_size=1)
    assert alone.k == 4 and np.bincount(alone.labels).min() == 1
    held = ward_clusters(far, min_size=5)
    assert held.k == 3 and np.bincount(held.labels).min() >= 5
    assert adjusted_rand_index(np.append(truth, 0), held.labels) == 1.0


def test_the_silhouette_cannot_choose_fewer_units_than_min_units() -> None:
    # Two far clusters of three close ones each: the silhouette alone keeps the two.
    y, truth = blobs((40, 40, 40, 40, 40, 40), seed=1)
    pair = np.where(truth < 3, 0, 1)
    y = y * 0.1 + 20.0 * pair[:, None]
    assert ward_clusters(y).k == 2
    bounded = ward_clusters(y, min_units=6)
    assert bounded.k == 6 and adjusted_rand_index(truth, bounded.labels) == 1.0
    assert ward_clusters(y[:4], min_units=6).k <= 4  # capped at the points there are
    with pytest.raises(ValueError, match="min_units"):
        ward_clusters(y, min_units=1)


def test_bad_input_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="finite"):
        ward_clusters(np.array([[0.0, np.nan], [1.0, 1.0]]))
    with pytest.raises(ValueError, match="shape"):
        ward_clusters(np.zeros(5))
    with pytest.raises(ValueError, match="k must be"):
        ward_clusters(np.zeros((4, 2)), k=5)
    with pytest.raises(ValueError, match="min_size"):
        ward_clusters(np.zeros((4, 2)), min_size=0)
    with pytest.raises(ValueError, match="sweep-prune or kmeans"):
        ward_clusters(np.zeros((MAX_POINTS + 1, 1)))
