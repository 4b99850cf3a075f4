"""ST-Isomap: plain Isomap when the constants are 1, the paper's figure-eight, projection."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from primitives.isomap import DisconnectedGraphWarning, STIsomap, nontrivial_knn
from primitives.isomap.graph import phase_space

LOOPS, PER_LOOP = 5, 100


def figure_eight(noise: float = 0.03, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A noisy figure-eight traversed LOOPS times; returns points and phase (0..2pi)."""
    t = np.linspace(0, 2 * np.pi * LOOPS, LOOPS * PER_LOOP, endpoint=False)
    x = np.c_[np.sin(t), np.sin(t) * np.cos(t)]
    x += np.random.default_rng(seed).normal(scale=noise, size=x.shape)
    return x, np.mod(t, 2 * np.pi)


def crossing_separation(e: np.ndarray, phase: np.ndarray) -> float:
    """Median distance between the two branches where the curve crosses itself, over the RMS radius.

    The figure-eight crosses itself at phase 0 and at phase pi, going in different directions.
    An embedding that folds the crossing together gives a value near 0.
    """
    a = np.abs(np.angle(np.exp(1j * phase))) < 0.1
    b = np.abs(np.angle(np.exp(1j * (phase - np.pi)))) < 0.1
    dab = np.sqrt(((e[a][:, None] - e[b][None]) ** 2).sum(-1)).min(1)
    return float(np.median(dab) / np.sqrt(((e - e.mean(0)) ** 2).sum(1).mean()))


def test_plain_isomap_matches_scikit_learn_on_a_swiss_roll() -> None:
    sklearn = pytest.importorskip("sklearn.manifold")
    from sklearn.datasets import make_swiss_roll

    x, _ = make_swiss_roll(600, noise=0.05, random_state=0)
    ours = STIsomap(n_components=2, n_neighbors=10).fit_transform(x)
    ref = sklearn.Isomap(n_components=2, n_neighbors=10).fit_transform(x)
    # Same embedding up to a sign per axis.
    for k in range(2):
        assert abs(np.corrcoef(ours[:, k], ref[:, k])[0, 1]) > 0.999


def test_grid_geodesics_are_preserved() -> None:
    g = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), -1).reshape(-1, 2)
    e = STIsomap(n_components=2, n_neighbors=4).fit_transform(g)
    d_in = np.abs(g[:, None] - g[None]).sum(-1)  # 4-neighbour geodesics are city-block
    d_out = np.sqrt(((e[:, None] - e[None]) ** 2).sum(-1))
    assert np.corrcoef(d_in.ravel(), d_out.ravel())[0, 1] > 0.95


def test_figure_eight_both_weightings_keep_the_crossing_apart() -> None:
    # Paper, figure 2: plain Isomap folds the crossing together; spatio-temporal neighbourhoods
    # (CTN and ATN) and phase-space weighting keep the two branches apart.
    x, phase = figure_eight()
    seq = np.zeros(len(x), dtype=int)
    plain = crossing_separation(STIsomap(n_components=3, n_neighbors=8).fit_transform(x), phase)
    st = crossing_separation(
        STIsomap(n_components=3, n_neighbors=4, nontrivial_window=10, c_ctn=10, c_atn=10).fit_transform(x, seq), phase
    )
    phased = crossing_separation(
        STIsomap(n_components=2, n_neighbors=8, phase_velocity_weight=100.0).fit_transform(x, seq), phase
    )
    assert plain < 0.06
    assert st > 2 * plain
    assert phased > 4 * plain


def test_adjacent_temporal_weight_flattens_toward_time_and_ctn_pulls_repetitions_together() -> None:
    x, phase = figure_eight()
    seq = np.zeros(len(x), dtype=int)
    time = np.arange(len(x))

    def loop_spread(e: np.ndarray) -> float:
        # Distance between the same phase on different loops, over the RMS radius.
        same = [np.flatnonzero(np.abs(np.angle(np.exp(1j * (phase - p)))) < 0.03) for p in (0.5, 2.0, 4.0)]
        d = [np.sqrt(((e[s][:, None] - e[s][None]) ** 2).sum(-1)).mean() for s in same]
        return float(np.mean(d) / np.sqrt(((e - e.mean(0)) ** 2).sum(1).mean()))

    def time_agreement(e: np.ndarray) -> float:
        # How much embedding distance follows elapsed time (1 on the 1-D temporal manifold).
        d = np.sqrt(((e[:, None] - e[None]) ** 2).sum(-1))
        return float(np.corrcoef(d.ravel(), np.abs(time[:, None] - time[None]).ravel())[0, 1])

    plain = STIsomap(n_components=2, n_neighbors=8).fit_transform(x)
    temporal = STIsomap(n_components=2, n_neighbors=4, nontrivial_window=10, c_atn=1000).fit_transform(x, seq)
    both = STIsomap(n_components=2, n_neighbors=4, nontrivial_window=10, c_atn=1000, c_ctn=1000).fit_transform(x, seq)
    assert time_agreement(plain) < 0.1
    assert time_agreement(temporal) > time_agreement(plain) + 0.25
    assert loop_spread(both) < 0.5 * loop_spread(temporal)


def test_nontrivial_neighbours_skip_the_same_stretch_of_trajectory() -> None:
    x, _ = figure_eight(noise=0.0)
    seq = np.zeros(len(x), dtype=int)
    idx, _ = nontrivial_knn(x, 3, seq, np.arange(len(x)), window=10)
    i = 225  # a quarter loop: away from the crossing, where the other branch is as close
    assert np.all(np.abs(idx[i] - i) > 10)
    # At most one match per stretch of another traversal.
    chosen = np.sort(idx[i])
    assert np.all(np.diff(chosen) > 10)
    # They are the same place on other loops.
    assert set(np.abs(idx[i] - i) % PER_LOOP) <= {0, 1, PER_LOOP - 1}


def test_out_of_sample_projection_of_training_points_is_exact_with_all_landmarks() -> None:
    x, _ = figure_eight(seed=1)
    iso = STIsomap(n_components=3, n_neighbors=6).fit(x)
    np.testing.assert_allclose(iso.transform(x[:50]), iso.embedding_[:50], atol=1e-6)
    # New points near training points land near their embeddings (within a few noise widths).
    near = x[:50] + np.random.default_rng(2).normal(scale=0.005, size=(50, 2))
    err = np.linalg.norm(iso.transform(near) - iso.embedding_[:50], axis=1)
    scale = np.sqrt((iso.embedding_**2).sum(1).mean())
    assert np.median(err) < 0.05 * scale


def test_projection_from_many_training_points_searches_a_tree_with_the_same_result(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from primitives.isomap import projection

    x, _ = figure_eight(seed=4)
    near = x[:40] + np.random.default_rng(3).normal(scale=0.02, size=(40, 2))
    monkeypatch.setattr(projection, "TREE_FROM", 10**9)
    iso = STIsomap(n_components=2, n_neighbors=6, n_landmarks=100).fit(x)
    exhaustive = iso.projector.project(near)
    assert iso.projector._tree is None
    monkeypatch.setattr(projection, "TREE_FROM", 0)
    iso = STIsomap(n_components=2, n_neighbors=6, n_landmarks=100).fit(x)
    tree = iso.projector.project(near)
    assert iso.projector._tree is not None
    np.testing.assert_allclose(tree[0], exhaustive[0], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(tree[1], exhaustive[1], rtol=1e-9)
    assert iso.projector.project(near[:1])[0].shape == (1, 2)
    stages = dataclasses.astuple(iso.fit_seconds_)
    assert len(stages) == 6 and all(t >= 0 for t in stages)


def test_landmark_mode_agrees_with_exact() -> None:
    x, _ = figure_eight(seed=3)
    exact = STIsomap(n_components=2, n_neighbors=8).fit_transform(x)
    land = STIsomap(n_components=2, n_neighbors=8, n_landmarks=120).fit_transform(x)
    d_e = np.sqrt(((exact[:, None] - exact[None]) ** 2).sum(-1))
    d_l = np.sqrt(((land[:, None] - land[None]) ** 2).sum(-1))
    assert np.corrcoef(d_e.ravel(), d_l.ravel())[0, 1] > 0.99


def test_landmark_triangulation_in_blocks_equals_all_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    from primitives.isomap import mds

    x, _ = figure_eight(seed=5)
    whole = STIsomap(n_components=2, n_neighbors=8, n_landmarks=120).fit_transform(x)
    monkeypatch.setattr(mds, "_TRIANGULATION_BLOCK", 7)  # 500 points: a short last block
    blocks = STIsomap(n_components=2, n_neighbors=8, n_landmarks=120).fit_transform(x)
    np.testing.assert_allclose(blocks, whole, rtol=0, atol=1e-12 * np.abs(whole).max())


def test_float32_input_gives_the_float64_embedding() -> None:
    x, _ = figure_eight(seed=4)
    a = STIsomap(n_components=2, n_neighbors=8).fit_transform(x)
    b = STIsomap(n_components=2, n_neighbors=8).fit_transform(x.astype(np.float32))
    np.testing.assert_allclose(np.abs(a), np.abs(b), atol=1e-4)


def test_disconnected_graph_is_joined_and_reported() -> None:
    x = np.r_[np.random.default_rng(0).normal(size=(30, 2)), 100 + np.random.default_rng(1).normal(size=(30, 2))]
    with pytest.warns(DisconnectedGraphWarning, match="2 connected components"):
        iso = STIsomap(n_components=2, n_neighbors=3).fit(x)
    assert iso.graph_counts_["components"] == 2
    assert np.all(np.isfinite(iso.embedding_))


def test_validation_messages() -> None:
    x, _ = figure_eight()
    with pytest.raises(ValueError, match=r"x must be 2-D \(n_samples, n_features\), got shape \(500,\)"):
        STIsomap().fit(x[:, 0])
    with pytest.raises(ValueError, match="x contains NaN"):
        STIsomap().fit(np.where(np.arange(1000).reshape(500, 2) == 7, np.nan, x))
    with pytest.raises(ValueError, match=r"sequence has shape \(3,\), expected \(500,\)"):
        STIsomap().fit(x, sequence=np.zeros(3))
    with pytest.raises(ValueError, match="contiguous"):
        STIsomap().fit(x, sequence=np.arange(500) % 2)
    with pytest.raises(ValueError, match="c_ctn and c_atn must be positive"):
        STIsomap(c_ctn=0).fit(x)
    with pytest.raises(RuntimeError, match="not fitted"):
        STIsomap().transform(x)
    iso = STIsomap(n_components=2).fit(x)
    with pytest.raises(ValueError, match="x has 3 features, but STIsomap is expecting 2 features"):
        iso.transform(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="W must be positive definite"):
        phase_space(x, x, w_vel=1.0, w_cross=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        STIsomap(n_components=2, n_neighbors=8).fit(x)  # a connected graph warns of nothing


def _nontrivial_by_definition(
    x: np.ndarray, k: int, sequence: np.ndarray, position: np.ndarray, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """Every other point by distance, each taken unless it lies within ``window`` of the row's
    own point or of one taken, on the same sequence: the rule, one point at a time."""
    d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(axis=2))
    indices, distances = np.full((len(x), k), -1), np.full((len(x), k), np.inf)
    for i in range(len(x)):
        taken = [i]
        for j in np.argsort(d[i], kind="stable"):
            if len(taken) > k:
                break
            if any(sequence[t] == sequence[j] and abs(position[t] - position[j]) <= window for t in taken):
                continue
            indices[i, len(taken) - 1], distances[i, len(taken) - 1] = j, d[i, j]
            taken.append(int(j))
    return indices, distances


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nontrivial_neighbours_follow_the_rule_point_by_point(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(240, 3))  # distinct distances: one answer, whatever the search's order
    sequence, position = np.repeat(np.arange(4), 60), np.tile(np.arange(60), 4)
    for window, k in ((0, 5), (2, 5), (6, 8), (40, 6)):
        idx, dist = nontrivial_knn(x, k, sequence, position, window)
        want_idx, want_dist = _nontrivial_by_definition(x, k, sequence, position, window)
        assert np.array_equal(idx, want_idx), (window, k)
        np.testing.assert_allclose(dist, want_dist, rtol=1e-12)


@pytest.mark.parametrize("window", [0, 3])
def test_the_tree_search_finds_the_neighbours_of_the_exhaustive_one(
    monkeypatch: pytest.MonkeyPatch, window: int
) -> None:
    from primitives.isomap import neighbors

    rng = np.random.default_rng(4)
    t = np.linspace(0, 40, 6000)
    x = np.column_stack([np.sin(t), np.cos(1.3 * t), np.sin(0.7 * t)]) + rng.normal(scale=0.01, size=(6000, 3))
    sequence, position = np.repeat(np.arange(6), 1000), np.tile(np.arange(1000), 6)
    monkeypatch.setattr(neighbors, "TREE_FROM", 10**9)
    exhaustive = nontrivial_knn(x, 10, sequence, position, window)
    monkeypatch.setattr(neighbors, "TREE_FROM", 0)
    tree = nontrivial_knn(x, 10, sequence, position, window)
    assert np.array_equal(exhaustive[0], tree[0])
    np.testing.assert_allclose(exhaustive[1], tree[1], rtol=1e-9)
    # More threads than blocks, several blocks per thread, and the k-d tree: the same neighbours.
    for jobs in (2, 3):
        threaded = nontrivial_knn(x, 10, sequence, position, window, jobs=jobs)
        assert np.array_equal(tree[0], threaded[0]) and np.array_equal(tree[1], threaded[1])
    monkeypatch.setattr(neighbors, "TREE_FROM", 10**9)
    threaded = nontrivial_knn(x, 10, sequence, position, window, jobs=2)
    assert np.array_equal(exhaustive[0], threaded[0]) and np.array_equal(exhaustive[1], threaded[1])
    with pytest.raises(ValueError, match="jobs must be a positive int, got 0"):
        nontrivial_knn(x, 10, sequence, position, window, jobs=0)


@pytest.mark.parametrize("tree_from", [0, 10**9])
def test_the_neighbour_search_also_keeps_each_points_nearest(monkeypatch: pytest.MonkeyPatch, tree_from: int) -> None:
    from primitives.isomap import neighbors
    from primitives.isomap.neighbors import knn, nontrivial_knn_and_nearest

    rng = np.random.default_rng(8)
    x = rng.normal(size=(3000, 4))
    sequence, position = np.repeat(np.arange(3), 1000), np.tile(np.arange(1000), 3)
    monkeypatch.setattr(neighbors, "TREE_FROM", tree_from)
    plain = knn(x, 15)
    for window, k in ((0, 3), (2, 3), (0, 20)):  # fewer, more, and more candidates than kept
        idx, dist, near_idx, near_dist = nontrivial_knn_and_nearest(x, k, sequence, position, window, 2, 15)
        expected = nontrivial_knn(x, k, sequence, position, window)
        assert np.array_equal(idx, expected[0]) and np.array_equal(dist, expected[1])
        assert np.array_equal(near_idx, plain[0])
        np.testing.assert_allclose(near_dist, plain[1], rtol=1e-9)
    assert nontrivial_knn_and_nearest(x[:5], 2, None, None, 0, 1, 15)[2].shape == (5, 4)  # n - 1 at most
    with pytest.raises(ValueError, match="nearest must be a non-negative int, got -1"):
        nontrivial_knn_and_nearest(x, 3, None, None, 0, 1, -1)


def test_large_components_are_joined_by_their_closest_pair() -> None:
    from primitives.isomap.graph import _closest_pair
    from primitives.isomap.neighbors import pairwise_sq_distances

    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(2500, 4)), rng.normal(size=(2100, 4)) + 6.0  # 5.25 M pairs: the tree
    i, j, length = _closest_pair(a, b)
    d = pairwise_sq_distances(a, b)
    assert (i, j) == np.unravel_index(int(np.argmin(d)), d.shape)
    assert length == pytest.approx(float(np.sqrt(d.min())))


def test_many_points_are_joined_in_rounds_by_each_components_closest_pair(monkeypatch: pytest.MonkeyPatch) -> None:
    from scipy.sparse.csgraph import connected_components

    from primitives.isomap import graph as graph_module
    from primitives.isomap.graph import _knn_graph, connect_components
    from primitives.isomap.neighbors import knn, pairwise_sq_distances

    rng = np.random.default_rng(6)
    blobs = [rng.normal(size=(3000, 3))] + [
        rng.normal(scale=0.05, size=(4, 3)) + 8 * rng.normal(size=3) for _ in range(12)
    ]
    x = np.vstack(blobs)
    idx, dist = knn(x, 3)
    knn_graph = _knn_graph(idx, dist, x.shape[0])
    _, before = connected_components(knn_graph, directed=False)
    monkeypatch.setattr(graph_module, "TREE_FROM", 0)
    with pytest.warns(DisconnectedGraphWarning):
        joined, n_comp = connect_components(knn_graph, x)
    assert n_comp >= 13 and connected_components(joined, directed=False)[0] == 1
    added = (joined - knn_graph).tocoo()
    assert added.nnz >= 2 * (n_comp - 1) and np.all(before[added.row] != before[added.col])
    # Each small cluster is joined by (at least) its own closest pair to the rest.
    for c in range(n_comp):
        inside = np.flatnonzero(before == c)
        if len(inside) > 10:
            continue
        closest = np.sqrt(pairwise_sq_distances(x[inside], x[before != c]).min())
        leaving = added.data[np.isin(added.row, inside)]
        assert leaving.min() == pytest.approx(closest, rel=1e-6)
    with pytest.warns(DisconnectedGraphWarning):
        threaded, _ = connect_components(knn_graph, x, jobs=2)
    assert (threaded != joined).nnz == 0
    # The neighbour search's own nearest points stand for the joining's query: the same edges
    # (their lengths from the exhaustive search's squared distances, to rounding).
    from primitives.isomap.neighbors import nontrivial_knn_and_nearest

    _, _, near_idx, near_dist = nontrivial_knn_and_nearest(x, 3, None, None, 0, 1, 15)
    with pytest.warns(DisconnectedGraphWarning):
        shared, _ = connect_components(knn_graph, x, nearest=(near_idx, near_dist))
    assert ((shared != 0) != (joined != 0)).nnz == 0
    np.testing.assert_allclose(shared.toarray(), joined.toarray(), rtol=1e-9, atol=1e-12)


def test_tight_components_far_apart_are_joined_by_a_pair_closest_from_both_sides(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from scipy.sparse.csgraph import connected_components

    from primitives.isomap import graph as graph_module
    from primitives.isomap.graph import _knn_graph, _near_pair, connect_components
    from primitives.isomap.neighbors import knn, pairwise_sq_distances

    rng = np.random.default_rng(7)
    # Three dense clouds, each point's 16 nearest its own: the representatives' path.
    x = np.vstack([rng.normal(scale=0.1, size=(400, 5)) + 5 * c for c in range(3)])
    idx, dist = knn(x, 5)
    monkeypatch.setattr(graph_module, "TREE_FROM", 0)
    with pytest.warns(DisconnectedGraphWarning):
        joined, n_comp = connect_components(_knn_graph(idx, dist, x.shape[0]), x)
    assert n_comp == 3 and connected_components(joined, directed=False)[0] == 1
    a, b = x[:400], x[400:800]
    i, j, length = _near_pair(a, b)
    # Closest from both sides: b[j] is a[i]'s nearest in b, and a[i] is b[j]'s nearest in a.
    assert j == int(np.argmin(pairwise_sq_distances(a[i : i + 1], b))) and i == int(
        np.argmin(pairwise_sq_distances(b[j : j + 1], a))
    )
    assert length <= 1.05 * np.sqrt(pairwise_sq_distances(a, b).min())


def test_many_tight_components_are_joined_with_fewer_representatives_each(monkeypatch: pytest.MonkeyPatch) -> None:
    from scipy.sparse.csgraph import connected_components

    from primitives.isomap import graph as graph_module
    from primitives.isomap.graph import _knn_graph, connect_components
    from primitives.isomap.neighbors import knn

    rng = np.random.default_rng(9)
    # 300 clouds of 20 points, each point's 16 nearest its own: more components than the
    # representatives' budget gives all their points.
    centres = rng.normal(scale=10.0, size=(300, 4))
    x = (centres[:, None, :] + rng.normal(scale=0.01, size=(300, 20, 4))).reshape(-1, 4)
    idx, dist = knn(x, 5)
    graph = _knn_graph(idx, dist, x.shape[0])
    searched: list[int] = []
    tree = graph_module.cKDTree

    class Counting(tree):  # type: ignore[misc, valid-type]
        def query(self, q, k=1, **kwargs):  # type: ignore[no-untyped-def]
            searched.append(len(q) * k)
            return super().query(q, k=k, **kwargs)

    monkeypatch.setattr(graph_module, "TREE_FROM", 0)
    monkeypatch.setattr(graph_module, "cKDTree", Counting)
    monkeypatch.setattr(graph_module, "_REPRESENTATIVE_BUDGET", 300 * 8 * 8)  # 8 each at first
    with pytest.warns(DisconnectedGraphWarning):
        joined, n_comp = connect_components(graph, x)
    assert n_comp == 300 and connected_components(joined, directed=False)[0] == 1
    # Every search after the first (every point's 16 nearest) stays within the budget.
    assert len(searched) > 1 and max(searched[1:]) <= graph_module._REPRESENTATIVE_BUDGET * 1.2
    added = (joined - graph).tocoo()
    assert np.all(added.row // 20 != added.col // 20)  # only edges between the clouds


def test_compiled_dijkstra_equals_scipys_over_any_number_of_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    from scipy.sparse.csgraph import dijkstra

    from primitives.isomap import dijkstra as compiled
    from primitives.isomap.graph import _knn_graph, geodesics
    from primitives.isomap.neighbors import knn

    x, _ = figure_eight()
    idx, dist = knn(x, 6)
    graph = _knn_graph(idx, dist, x.shape[0])
    expected = dijkstra(graph, directed=True)
    assert np.array_equal(geodesics(graph), expected)
    monkeypatch.setattr(compiled, "CHUNK", 7)  # 72 chunks: the threads take turns
    for jobs in (1, 2, 3):
        got = compiled.shortest_paths(graph, jobs=jobs)
        assert got.flags.writeable and np.array_equal(got, expected)
    some = np.array([3, 250, 499, 0])
    assert np.array_equal(compiled.shortest_paths(graph, some, jobs=2), expected[some])
    assert compiled.shortest_paths(graph, np.array([], dtype=int)).shape == (0, x.shape[0])


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 30),
    density=st.floats(0.0, 0.5),
    zeros=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
def test_compiled_dijkstra_equals_scipys_on_any_directed_graph(n: int, density: float, zeros: bool, seed: int) -> None:
    """Directed edges, unreachable points, ties and edges of length 0 stored explicitly."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    from primitives.isomap.dijkstra import shortest_paths

    rng = np.random.default_rng(seed)
    dense = np.where(rng.random((n, n)) < density, rng.integers(0, 4, (n, n)) * 0.5, np.nan)
    rows, cols = np.nonzero(~np.isnan(dense))
    lengths = dense[rows, cols] if zeros else dense[rows, cols] + 0.25
    graph = sp.csr_matrix((lengths, (rows, cols)), shape=(n, n))
    assert np.array_equal(shortest_paths(graph, jobs=2), dijkstra(graph, directed=True))


def test_compiled_dijkstra_without_a_place_for_its_cache_compiles_anyway(monkeypatch: pytest.MonkeyPatch) -> None:
    import numba
    import scipy.sparse as sp

    from primitives.isomap import dijkstra

    real = numba.njit

    def no_cache(*args: object, **kwargs: object) -> object:
        if kwargs.get("cache"):
            raise RuntimeError("cannot cache function '_rows': no locator available for file")
        return real(*args, **kwargs)

    monkeypatch.setattr(numba, "njit", no_cache)
    monkeypatch.setattr(dijkstra, "_kernel", None)
    graph = sp.csr_matrix(np.array([[0.0, 2.0, 0.0], [2.0, 0.0, 1.5], [0.0, 1.5, 0.0]]))
    assert np.array_equal(dijkstra.shortest_paths(graph, np.array([0])), [[0.0, 2.0, 3.5]])
    assert type(dijkstra._kernel._cache).__name__ == "NullCache"  # compiled here, not cached


def test_compiled_dijkstra_checks_its_arguments() -> None:
    import scipy.sparse as sp

    from primitives.isomap.dijkstra import shortest_paths

    good = sp.csr_matrix(np.array([[0.0, 1.0], [1.0, 0.0]]))
    with pytest.raises(ValueError, match=r"graph must be square, got shape \(2, 3\)"):
        shortest_paths(sp.csr_matrix(np.ones((2, 3))))
    with pytest.raises(ValueError, match="edge lengths must be finite and non-negative"):
        shortest_paths(sp.csr_matrix(np.array([[0.0, -1.0], [1.0, 0.0]])))
    with pytest.raises(ValueError, match="edge lengths must be finite and non-negative"):
        shortest_paths(sp.csr_matrix(np.array([[0.0, np.inf], [1.0, 0.0]])))
    with pytest.raises(ValueError, match=r"sources must be point indices in \[0, 2\), got 0\.\.2"):
        shortest_paths(good, np.array([0, 2]))
    with pytest.raises(ValueError, match="jobs must be a positive int, got 0"):
        shortest_paths(good, jobs=0)


def test_the_centring_in_blocks_and_threads_is_the_double_centring() -> None:
    from primitives.isomap import mds

    rng = np.random.default_rng(2)
    d = rng.random((203, 203)) * 5.0
    d = d + d.T  # 203 rows: the last block is short
    sq = d**2
    expected = -0.5 * (sq - sq.mean(axis=0)[None, :] - sq.mean(axis=1)[:, None] + sq.mean())
    one, col_one = mds._double_centre_sq(d, jobs=1)
    np.testing.assert_allclose(one, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(col_one, sq.mean(axis=0), rtol=1e-13)
    for jobs in (2, 7, 50):
        many, col_many = mds._double_centre_sq(d.copy(), overwrite=True, jobs=jobs)
        assert np.array_equal(one, many) and np.array_equal(col_one, col_many)
    assert np.array_equal(d, (d + d.T) / 2)  # without overwrite, d itself is left alone


@pytest.mark.parametrize("n_landmarks", [None, 60])
def test_a_fit_over_two_threads_is_the_same_fit(monkeypatch: pytest.MonkeyPatch, n_landmarks: int | None) -> None:
    from primitives.isomap import estimator, graph

    x, _ = figure_eight()
    one = STIsomap(n_components=2, n_neighbors=8, n_landmarks=n_landmarks).fit(x)
    # Every result counts as large, and two jobs are two threads even on one core.
    monkeypatch.setattr(graph, "PARALLEL_FROM", 0)
    monkeypatch.setattr(estimator, "resolve_jobs", lambda n_jobs: 2)
    jobs_used: list[int] = []
    real = graph.shortest_paths

    def counted(g: object, sources: object = None, jobs: int = 1) -> np.ndarray:
        jobs_used.append(jobs)
        return real(g, sources, jobs)  # type: ignore[arg-type]

    monkeypatch.setattr(graph, "shortest_paths", counted)
    two = STIsomap(n_components=2, n_neighbors=8, n_landmarks=n_landmarks, n_jobs=2).fit(x)
    assert jobs_used == [2]
    assert np.array_equal(one.embedding_, two.embedding_)
    assert np.array_equal(one.transform(x[:20] + 0.01), two.transform(x[:20] + 0.01))


def test_n_jobs_is_checked() -> None:
    from primitives.isomap.parallel import resolve_jobs

    x, _ = figure_eight()
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match=r"n_jobs must be None, -1 or a positive int, got"):
            STIsomap(n_jobs=bad).fit(x)  # type: ignore[arg-type]
    assert resolve_jobs(None) == 1 and 1 <= resolve_jobs(-1) == resolve_jobs(10_000)


@pytest.mark.parametrize("tree_from", [10**9, 0])
def test_the_nearest_point_of_another_group_is_found_however_far(
    monkeypatch: pytest.MonkeyPatch, tree_from: int
) -> None:
    """Tight groups far apart: every point's many nearest are its own group's, yet the distance is exact."""
    from primitives.isomap import neighbors

    rng = np.random.default_rng(5)
    centres = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 9.0, 0.0], [5.0, 9.0, 3.0]])
    groups = np.repeat(np.arange(4), [300, 40, 500, 7])
    x = centres[groups] + rng.normal(scale=0.05, size=(len(groups), 3))
    brute = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    brute[groups[:, None] == groups[None, :]] = np.inf
    monkeypatch.setattr(neighbors, "TREE_FROM", tree_from)
    found = neighbors.nearest_other_group(x, groups)
    np.testing.assert_allclose(found, brute.min(axis=1), rtol=1e-9)
    assert np.all(found > 4.0)  # no point's own group counts
    assert np.all(np.isinf(neighbors.nearest_other_group(x, np.zeros(len(x)))))
    with pytest.raises(ValueError, match="groups"):
        neighbors.nearest_other_group(x, groups[:-1])


def test_projection_of_one_point_compiled_is_the_array_path() -> None:
    from primitives.data.synthetic import perform
    from primitives.training.trainer import TrainerConfig, train

    p = perform(seed=0)
    vocab = train([p.motion], p.ranges(), TrainerConfig(segmentation="labels"))
    stacked = vocab.runtime.stacked
    assert stacked is not None
    train_points = np.hstack([s.projector.train for s in vocab.substructures])
    rng = np.random.default_rng(5)
    for i in range(40):
        point = train_points[(7 * i) % len(train_points)] + rng.normal(scale=0.5, size=train_points.shape[1])
        one = stacked.project(point[None, :])[0]  # one row: the compiled kernel
        want = stacked.project(np.vstack([point, point]))[0]  # two rows: the array path
        np.testing.assert_allclose(one, want, rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match=r"x has shape \(1, 3\), but the projectors expect"):
        stacked.project(np.zeros((1, 3)))
