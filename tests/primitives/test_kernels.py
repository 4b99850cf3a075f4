"""The live path's compiled kernels: the numpy paths' features, descriptors and nearest points."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from primitives.data.synthetic import perform
from primitives.isomap.neighbors import pairwise_sq_distances
from primitives.recognize.kernels import describe, nearest, nearest_with_units, store_features
from primitives.represent.features import FeatureLayout
from primitives.represent.window_plan import resample_matrix


def test_stored_features_are_the_layouts_features_in_the_ring() -> None:
    motion = perform(seed=3).motion
    for convention in ("acclaim", "bvh"):
        layout = FeatureLayout.from_channels(motion.channels, convention=convention)
        values = motion.values[:50] + np.random.default_rng(1).normal(scale=400.0, size=(50, len(motion.channels)))
        length = 7
        buffer = np.full((2 * length, layout.size), np.nan)
        store_features(layout, values[:30], buffer, 0)
        store_features(layout, values[30:33], buffer, 30)  # rows 30 % 7 = 2, 3, 4
        want = layout.transform(values[:33])
        for frame in range(26, 33):  # the newest seven, each in both copies of its row
            np.testing.assert_allclose(buffer[frame % length], want[frame], rtol=0, atol=1e-12)
            np.testing.assert_allclose(buffer[frame % length + length], want[frame], rtol=0, atol=1e-12)


def test_described_window_is_the_plans_products() -> None:
    rng = np.random.default_rng(2)
    n_features, n_dims, n_samples = 11, 6, 4
    traj, spread = rng.normal(size=(n_samples * n_features, n_dims)), rng.normal(size=(n_features, n_dims))
    bias = rng.normal(size=n_dims)
    for n_frames in (1, 2, 9, 30):
        window = rng.normal(size=(n_frames, n_features))
        resampling = resample_matrix(n_frames, n_samples)
        want = (resampling @ window).reshape(-1) @ traj + window.std(axis=0) @ spread - bias
        np.testing.assert_allclose(describe(window, resampling, traj, spread, bias), want, rtol=1e-12, atol=1e-12)
    ring = rng.normal(size=(20, n_features))  # a window is a slice of the ring buffer
    want = (resample_matrix(10, n_samples) @ ring[3:13]).reshape(-1) @ traj + ring[3:13].std(axis=0) @ spread - bias
    got = describe(ring[3:13], resample_matrix(10, n_samples), traj, spread, bias)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="window and resampling must be 2-d"):
        describe(ring[3], resample_matrix(10, n_samples), traj, spread, bias)
    with pytest.raises(ValueError, match=r"do not fit: need \(n, f\), \(s, n\)"):
        describe(ring[3:12], resample_matrix(10, n_samples), traj, spread, bias)


@settings(max_examples=60, deadline=None)
@given(
    m=st.integers(1, 40),
    d=st.integers(1, 6),
    k=st.integers(1, 8),
    ties=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_nearest_points_are_the_smallest_squared_distances(m: int, d: int, k: int, ties: bool, seed: int) -> None:
    rng = np.random.default_rng(seed)
    points = rng.integers(-2, 3, size=(m, d)).astype(float) if ties else rng.normal(size=(m, d))
    point = rng.integers(-2, 3, size=d).astype(float) if ties else rng.normal(size=d)
    sq = np.einsum("ij,ij->i", points, points)
    index, d2 = nearest(point, np.ascontiguousarray(points.T), sq, k)
    full = pairwise_sq_distances(point[None, :], points, sq)[0]
    want = np.lexsort((np.arange(m), full))[: min(k, m)]  # by distance, ties to the lower index
    assert index.shape == (min(k, m),)
    np.testing.assert_allclose(d2, full[want], rtol=0, atol=1e-12)
    if ties:
        np.testing.assert_array_equal(index, want)
    assert np.all(np.diff(d2) >= 0)


@settings(max_examples=60, deadline=None)
@given(m=st.integers(1, 40), n_units=st.integers(1, 6), k=st.integers(1, 4), seed=st.integers(0, 2**16))
def test_each_units_nearest_point_comes_in_the_same_pass(m: int, n_units: int, k: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    points, point = rng.normal(size=(m, 3)), rng.normal(size=3)
    units = rng.integers(0, n_units, size=m).astype(np.int64)
    sq = np.einsum("ij,ij->i", points, points)
    columns = np.ascontiguousarray(points.T)
    index, d2, by_unit = nearest_with_units(point, columns, sq, units, n_units, k)
    alone = nearest(point, columns, sq, k)
    np.testing.assert_array_equal(index, alone[0])
    np.testing.assert_array_equal(d2, alone[1])
    full = pairwise_sq_distances(point[None, :], points, sq)[0]
    want = [full[units == u].min() if (units == u).any() else np.inf for u in range(n_units)]
    np.testing.assert_allclose(by_unit, want, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="units must lie in"):
        nearest_with_units(point, columns, sq, units, int(units.max()), k)
    with pytest.raises(ValueError, match="units must be int64"):
        nearest_with_units(point, columns, sq, units.astype(np.int32), n_units, k)


def test_nearest_of_one_point_is_the_argmin() -> None:
    points = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [3.0, 0.0]])
    sq = np.einsum("ij,ij->i", points, points)
    index, d2 = nearest(np.array([1.0, 1.0]), np.ascontiguousarray(points.T), sq, 1)
    assert index.tolist() == [1] and d2.tolist() == [0.0]  # of the two equal points, the first
    with pytest.raises(ValueError):
        nearest(np.array([1.0, 1.0]), np.ascontiguousarray(points.T), sq, 0)
