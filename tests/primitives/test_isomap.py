"""ST-Isomap: plain Isomap when the constants are 1, the paper's figure-eight, projection."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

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


def test_landmark_mode_agrees_with_exact() -> None:
    x, _ = figure_eight(seed=3)
    exact = STIsomap(n_components=2, n_neighbors=8).fit_transform(x)
    land = STIsomap(n_components=2, n_neighbors=8, n_landmarks=120).fit_transform(x)
    d_e = np.sqrt(((exact[:, None] - exact[None]) ** 2).sum(-1))
    d_l = np.sqrt(((land[:, None] - land[None]) ** 2).sum(-1))
    assert np.corrcoef(d_e.ravel(), d_l.ravel())[0, 1] > 0.99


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
