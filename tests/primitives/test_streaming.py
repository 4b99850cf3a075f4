"""The live recognizer's window state: the same descriptors and projections as the batch path."""

from __future__ import annotations

import gc
import weakref
from dataclasses import replace

import numpy as np
import pytest

from primitives.data.synthetic import perform
from primitives.isomap.projection import StackedProjector
from primitives.recognize.recognizer import assign
from primitives.recognize.streaming import WindowEncoder
from primitives.represent.window_plan import resample_matrix
from primitives.segment.resampling import resample
from primitives.training.trainer import TrainerConfig, train
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary


@pytest.fixture(scope="module")
def vocab() -> Vocabulary:
    p = perform(seed=0)
    return train([p.motion], p.ranges(), TrainerConfig(segmentation="labels"))


def test_resample_matrix_is_resample() -> None:
    x = np.random.default_rng(0).normal(size=(41, 5))
    for n_frames, n_samples in [(41, 8), (7, 8), (1, 4), (2, 2)]:
        assert np.allclose(resample_matrix(n_frames, n_samples) @ x[:n_frames], resample(x[:n_frames], n_samples))
    with pytest.raises(ValueError, match="n_frames and n_samples must be >= 1"):
        resample_matrix(0, 8)


def test_resample_is_linear_interpolation_at_linspace_positions() -> None:
    x = np.random.default_rng(1).normal(size=(300, 3))
    for n_frames in (2, 3, 7, 120, 300):
        for n_samples in (1, 2, 5, 40, 119, 997):
            src = np.linspace(0.0, n_frames - 1, n_samples)
            lo = np.floor(src).astype(np.int64)
            hi = np.minimum(lo + 1, n_frames - 1)
            frac = (src - lo)[:, None]
            expected = x[:n_frames][lo] * (1.0 - frac) + x[:n_frames][hi] * frac
            assert np.array_equal(resample(x[:n_frames], n_samples), expected)


def test_window_encoder_equals_the_batch_descriptors_frame_by_frame(vocab: Vocabulary) -> None:
    values = perform(seed=5).motion.values[:200]
    feats = vocab.frame_features(values)
    length = vocab.manifest.window_frames
    encoder = WindowEncoder(vocab)
    for t, row in enumerate(values):  # the first windows are short, then full and sliding
        encoder.push(row)
        got = np.hstack(encoder.points())
        want = np.hstack(vocab.window_points(feats, np.array([t]), length))
        assert np.allclose(got, want, rtol=0, atol=1e-8), t
    assert encoder.frames == 200 and encoder.window().shape[0] == length
    encoder.reset()
    with pytest.raises(ValueError, match="no frame pushed yet"):
        encoder.window()
    encoder.push(values[0])
    assert np.allclose(np.hstack(encoder.points()), np.hstack(vocab.window_points(feats, np.array([0]), length)))


def test_the_velocity_part_folds_into_the_live_products_exactly(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from primitives.represent.descriptors import DescriptorSpec, segment_descriptor, window_descriptors

    p = perform(seed=0)
    config = TrainerConfig(segmentation="windows", descriptor_velocity=4.0, behavior_iterations=0)
    moving = train([p.motion], p.ranges(), config)
    assert moving.manifest.descriptor_velocity == 4.0 and moving.descriptor.velocity_weight == 4.0
    loaded = Vocabulary.load(moving.save(tmp_path / "moving.vocab"))
    assert loaded.descriptor == moving.descriptor
    values = perform(seed=5).motion.values[:160]
    feats = moving.frame_features(values)
    length = moving.manifest.window_frames
    encoder = WindowEncoder(moving)
    for t, row in enumerate(values):  # short windows first, then full and sliding
        encoder.push(row)
        got = np.hstack(encoder.points())
        want = np.hstack(moving.window_points(feats, np.array([t]), length))
        assert np.allclose(got, want, rtol=0, atol=1e-9), t
    # The part itself: each sample's step to the next, weighted, after the spread.
    x = np.random.default_rng(3).normal(size=(30, 4))
    spec = DescriptorSpec(8, 2.0, 3.0)
    samples = resample(x, 8)
    tail = segment_descriptor(x, spec)[9 * 4 :]
    assert tail.shape == (7 * 4,) and spec.size(4) == 16 * 4
    np.testing.assert_allclose(tail, 3.0 * np.diff(samples, axis=0).ravel() / np.sqrt(7), rtol=0, atol=1e-12)
    np.testing.assert_allclose(window_descriptors(x, np.array([29]), 30, spec)[0], segment_descriptor(x, spec))
    assert DescriptorSpec(8, 2.0).size(4) == 9 * 4
    with pytest.raises(ValueError, match="velocity_weight must be >= 0"):
        DescriptorSpec(8, 2.0, -1.0)


def test_frames_read_at_any_interval_give_the_same_windows(vocab: Vocabulary) -> None:
    # Features are evaluated when a window is read, for every frame pushed since: reading after
    # 1, 5, or more than a window's worth of frames must give the frames' own features.
    values = perform(seed=6).motion.values[:300]
    length = vocab.manifest.window_frames
    encoder = WindowEncoder(vocab)
    feats = np.vstack([encoder.layout.transform(row[None, :]) for row in values])  # frame by frame
    reads = set(np.cumsum([1, 5, 1, length + 7, 3, 2 * length + 1, 6]).tolist())
    for t, row in enumerate(values):
        encoder.push(row)
        if t + 1 in reads:
            want = feats[max(0, t + 1 - length) : t + 1]
            np.testing.assert_allclose(encoder.window(), want, rtol=0, atol=1e-12, err_msg=str(t))
    row = values[0].copy()
    encoder.push(row)
    row[:] = 1e3  # the caller's array changes after the push: the stored frame must not
    np.testing.assert_allclose(encoder.window()[-1], feats[0], rtol=0, atol=1e-12)


def test_performers_share_one_plan_per_vocabulary_and_length(vocab: Vocabulary, tmp_path) -> None:  # type: ignore[no-untyped-def]
    values = perform(seed=6).motion.values[:90]
    a, b, shorter = WindowEncoder(vocab), WindowEncoder(vocab), WindowEncoder(vocab, 20)
    assert a._traj is b._traj and a._resampling is b._resampling
    assert shorter._resampling is not a._resampling and shorter._resampling.shape[1] == 20
    assert a._buffer is not b._buffer  # each performer's frames are its own
    for row in values:
        a.push(row)
    b.push(values[0])
    assert not np.allclose(np.hstack(a.points()), np.hstack(b.points()))
    with pytest.raises(ValueError, match="length must be >= 1"):
        vocab.runtime.encoder_plan(0)
    with pytest.raises(ValueError, match="length must be >= 1"):
        WindowEncoder(vocab, 0)
    # The plan goes with its vocabulary: another has its own, and nothing global keeps it alive.
    other = Vocabulary.load(vocab.save(tmp_path / "other.vocab"))
    length = other.manifest.window_frames
    assert WindowEncoder(other)._traj is other.runtime.encoder_plan(length).traj
    assert other.runtime.encoder_plan(length) is not vocab.runtime.encoder_plan(length)
    runtime = weakref.ref(other.runtime)
    del other
    gc.collect()
    assert runtime() is None


def test_windows_of_every_length_together_equal_the_batch_descriptors(vocab: Vocabulary) -> None:
    # Streams that began at different times: short windows of several lengths (two of one
    # length), a window just full, and sliding ones, described in one call.
    from primitives.recognize.streaming import points_together

    length = vocab.manifest.window_frames
    counts = [1, 3, 3, length - 1, length, length + 5, 2 * length + 3]
    streams = [perform(seed=30 + i).motion.values[:n] for i, n in enumerate(counts)]
    encoders = [WindowEncoder(vocab) for _ in streams]
    for encoder, values in zip(encoders, streams, strict=True):
        encoder.extend(values, evaluate=False)
    got = np.hstack(points_together(encoders))
    for i, values in enumerate(streams):
        feats = vocab.frame_features(values)
        want = np.hstack(vocab.window_points(feats, np.array([len(values) - 1]), length))[0]
        np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-8, err_msg=str(counts[i]))
    with pytest.raises(ValueError, match="no frame pushed yet"):
        points_together([WindowEncoder(vocab)])


def test_stacked_projection_equals_each_projector(vocab: Vocabulary) -> None:
    projectors = [s.projector for s in vocab.substructures]
    stacked = StackedProjector.stack(projectors)
    assert stacked is not None
    widths = [p.train.shape[1] for p in projectors]
    x = np.random.default_rng(1).normal(size=(StackedProjector.chunk + 7, sum(widths)))  # two chunks
    bounds = np.cumsum([0, *widths])
    each = [p.project(x[:, a:b])[0] for p, a, b in zip(projectors, bounds[:-1], bounds[1:], strict=True)]
    assert np.allclose(stacked.project(x), np.stack(each, axis=1), rtol=0, atol=1e-10)
    # The vocabulary's substructures hold views of the stack, not copies.
    assert vocab.stacked is not None
    assert all(np.shares_memory(p.geodesic, vocab.stacked.geodesic) for p in projectors)
    other = replace(projectors[1], pinv=projectors[1].pinv[:-1])
    assert StackedProjector.stack([projectors[0], other]) is None
    with pytest.raises(ValueError, match=r"the projectors expect \(m, "):
        stacked.project(x[:, :3])


def test_assign_votes_among_the_nearest_reference_points(vocab: Vocabulary) -> None:
    values = perform(seed=6).motion.values
    feats = vocab.frame_features(values)
    ends = np.arange(60, len(values), 37)
    reduced = vocab.window_points(feats, ends, vocab.manifest.window_frames)
    ref = vocab.runtime.reference(stream=True)
    reference, units, threshold = ref.points, ref.units, ref.unknown_distance
    body = np.hstack(reduced)
    distances = np.linalg.norm(body[:, None, :] - reference[None], axis=2)
    assert vocab.recognizer.recognize_neighbors == 1
    for k in (1, 5):
        decisions = assign(vocab.with_recognizer(RecognizerSettings(recognize_neighbors=k)), reduced, stream=True)
        for row, decision in enumerate(decisions):
            nearest = np.argsort(distances[row])[:k]
            votes: dict[int, float] = {}
            for j in nearest:
                votes[int(units[j])] = votes.get(int(units[j]), 0.0) + 1.0 / (distances[row, j] + 1e-9 * threshold)
            best = max(votes, key=lambda u: votes[u])
            assert decision.distance == pytest.approx(distances[row, nearest[0]] / threshold)
            if decision.distance <= 1.0:
                assert decision.unit == best
                assert decision.confidence == pytest.approx(votes[best] / sum(votes.values()))
            else:
                assert decision.unit == -1 and decision.confidence == 0.0
    assert np.allclose(np.stack([d.embedding for d in decisions]), vocab.project(reduced))
