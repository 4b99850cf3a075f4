"""Parameterized action primitives: interpolation, span, pre/post conditions, real data invariants."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from primitives.data.synthetic import default_training_set
from primitives.synthesis.action import ActionPrimitive, align_turns
from primitives.synthesis.interpolation import fit_rbf, shepard_weights
from primitives.training.trainer import train
from primitives.vocab.vocabulary import Vocabulary


def test_shepard_and_rbf_reproduce_the_examples() -> None:
    rng = np.random.default_rng(0)
    params, values = rng.normal(size=(6, 2)), rng.normal(size=(6, 4))
    for i in range(6):
        assert np.allclose(shepard_weights(params[i], params), np.eye(6)[i])
    rbf = fit_rbf(params, values)
    for i in range(6):
        np.testing.assert_allclose(rbf(params[i]), values[i], atol=1e-8)
    w = shepard_weights(np.zeros(2), params)
    assert np.all(w >= 0) and np.isclose(w.sum(), 1.0)
    # With a linear polynomial part, a linear function is reproduced exactly between the examples;
    # with the default constant part, a constant is.
    linear = params @ np.array([[1.0], [-2.0]]) + 0.5
    assert np.isclose(fit_rbf(params, linear, degree=1)(np.array([0.3, -0.1]))[0], 0.3 + 0.2 + 0.5)
    assert np.isclose(fit_rbf(params, np.full((6, 1), 4.0))(np.array([0.3, -0.1]))[0], 4.0)
    with pytest.raises(ValueError, match="degree must be 0 or 1"):
        fit_rbf(params, values, degree=2)


def test_whole_turns_are_aligned_before_interpolating() -> None:
    a = np.full((10, 2), 30.0)
    b = a + np.array([720.0, -360.0])
    np.testing.assert_allclose(align_turns(b, a.mean(axis=0)), a)


def _primitive() -> ActionPrimitive:
    t = np.linspace(0, 1, 40)[:, None]
    segments = [np.hstack([amp * np.sin(np.pi * t), amp * t]) for amp in (10.0, 20.0, 30.0, 40.0)]
    embedding = np.array([[1.0, 0.0], [2.0, 0.1], [3.0, -0.1], [4.0, 0.0]])
    return ActionPrimitive.from_segments(0, "raise", segments, embedding, fps=40.0, n_samples=20)


def test_synthesis_stays_in_span_and_says_when_it_clamps() -> None:
    primitive = _primitive()
    inside = primitive.synthesize(primitive.params.mean(axis=0))
    assert not inside.clamped
    peak = inside.frames[:, 0].max()
    assert 10.0 <= peak <= 40.0
    outside = primitive.synthesize(primitive.params.max(axis=0) * 10)
    assert outside.clamped
    assert outside.frames[:, 0].max() <= 40.0 + 1e-6
    with pytest.raises(ValueError, match=r"params has shape \(5,\), primitive 'raise' takes"):
        primitive.synthesize(np.zeros(5))
    exact = primitive.synthesize(primitive.params[0], method="rbf", n_frames=20)
    np.testing.assert_allclose(exact.frames, primitive.instances[0], atol=1e-6)


def test_interpolation_is_the_synthesis_before_resampling() -> None:
    from primitives.segment.resampling import resample

    primitive = _primitive()
    for method in ("rbf", "shepard"):
        for p in (primitive.params[1], primitive.params.mean(axis=0), primitive.params.max(axis=0) * 10):
            shape = primitive.interpolate(p, method=method)
            synthesis = primitive.synthesize(p, method=method)
            assert shape.trajectory.shape == primitive.instances.shape[1:]
            assert primitive.durations.min() <= shape.duration <= primitive.durations.max()
            assert len(synthesis.frames) == max(2, round(shape.duration * primitive.fps))
            np.testing.assert_array_equal(synthesis.frames, resample(shape.trajectory, len(synthesis.frames)))
            assert shape.clamped == synthesis.clamped and np.array_equal(shape.params, synthesis.params)
    # At an instance's own parameters, its duration comes back.
    assert np.isclose(primitive.interpolate(primitive.params[2]).duration, primitive.durations[2])


def test_pre_and_postconditions_are_where_instances_start_and_end() -> None:
    primitive = _primitive()
    start, _radius = primitive.precondition
    np.testing.assert_allclose(start, 0.0, atol=1e-9)
    end, end_radius = primitive.postcondition
    assert end[1] == pytest.approx(25.0) and end_radius == pytest.approx(np.hypot(15.0, 15.0 * np.sin(np.pi)), abs=1e-6)
    # Parameters chosen for a start pose begin near it.
    target = primitive.instances[2, 0]
    frames = primitive.synthesize(primitive.params_for_start(target)).frames
    assert np.abs(frames[0] - target).max() < 1.0


@pytest.mark.mocap
@pytest.mark.slow  # trains on all four CMU trials (over 2 min on a slow day): python -m pytest -m slow
def test_real_primitives_stay_within_the_span_of_their_instances(cmu_vocab) -> None:  # type: ignore[no-untyped-def]
    _, vocab = cmu_vocab
    rng = np.random.default_rng(0)
    checked = 0
    for primitive in vocab.primitives.values():
        if len(primitive.instances) < 3:
            continue
        inst = primitive.instances.reshape(len(primitive.instances), -1)
        spread = max(np.linalg.norm(a - b) for a in inst for b in inst)
        low, high = primitive.params.min(axis=0), primitive.params.max(axis=0)
        for _ in range(5):
            p = rng.uniform(low, high)
            for method in ("rbf", "shepard"):
                frames = primitive.synthesize(p, method=method, n_frames=primitive.instances.shape[1]).frames
                nearest = min(np.linalg.norm(frames.ravel() - i) for i in inst)
                assert nearest <= spread
        checked += 1
    assert checked >= 5
    # A synthesized behavior has no joint jump at its action boundaries beyond training's largest step.
    from primitives.synthesis.behavior import link

    behavior = max(vocab.behaviors, key=lambda b: b.size)
    actions = behavior.walk(8)
    pieces = [len(vocab.primitives[a].synthesize().frames) for a in actions]
    trajectory = link(vocab.primitives, actions, vocab.max_step)
    steps = np.abs(np.diff(trajectory, axis=0)).max(axis=1)
    assert len(trajectory) >= sum(pieces) - len(actions)
    assert steps.max() <= vocab.max_step


def test_primitives_and_behaviors_survive_the_file(tmp_path: Path) -> None:
    motions, ranges = default_training_set()
    vocab = train(motions, ranges)
    back = Vocabulary.load(vocab.save(tmp_path / "v.vocab"))
    assert back.primitives.keys() == vocab.primitives.keys()
    for unit, primitive in vocab.primitives.items():
        a = primitive.synthesize(method="shepard").frames
        b = back.primitives[unit].synthesize(method="shepard").frames
        np.testing.assert_allclose(a, b, atol=1e-4)  # instances are stored as float32
    assert [b.actions for b in back.behaviors] == [b.actions for b in vocab.behaviors]


def test_rbf_survives_coincident_and_too_few_examples() -> None:
    values = np.array([[1.0, 0.0], [1.0, 0.0], [3.0, 2.0]])
    coincident = fit_rbf(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]), values)  # a singular system
    got = coincident(np.array([0.0, 0.0]))
    assert np.all(np.isfinite(got)) and np.allclose(got, [1.0, 0.0], atol=1e-4)
    few = fit_rbf(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[1.0], [2.0]]))  # fewer than d + 1
    assert np.isclose(few(np.array([0.0, 0.0]))[0], 1.0) and np.isclose(few(np.array([1.0, 0.0]))[0], 2.0)
    with pytest.raises(ValueError, match="expected \\(n, d\\) and \\(n, n_values\\)"):
        fit_rbf(np.zeros((3, 2)), np.zeros((4, 1)))


@given(
    n=st.integers(1, 120),
    w=st.integers(1, 40),
    c=st.integers(1, 12),
    seed=st.integers(0, 2**31 - 1),
    turns=st.booleans(),
)
@settings(max_examples=150, deadline=None)
def test_the_phase_is_the_argmin_of_the_weighted_window_distance(
    n: int, w: int, c: int, seed: int, turns: bool
) -> None:
    from primitives.synthesis.phase import align_phase

    rng = np.random.default_rng(seed)
    trajectory = np.cumsum(rng.normal(size=(n, c)), axis=0) * 5.0 + (3000.0 if turns else 0.0)
    observed = np.cumsum(rng.normal(size=(w, c)), axis=0) * 5.0
    # The definition, term by term: the window at every end, before the start the start pose.
    shifted = observed - 360.0 * np.round((observed.mean(axis=0) - trajectory.mean(axis=0)) / 360.0)
    padded = np.vstack([np.repeat(trajectory[:1], w - 1, axis=0), trajectory])
    rows = np.unique(np.round(np.linspace(0, w - 1, min(w, 10))).astype(int))
    weights = np.linspace(0.5, 1.0, w)[rows]
    cost = [sum(weights[k] * np.sum((padded[e + r] - shifted[r]) ** 2) for k, r in enumerate(rows)) for e in range(n)]
    found = align_phase(trajectory, observed)
    assert cost[found] <= min(cost) * (1 + 1e-9) + 1e-9


def test_the_phase_of_an_observed_window_is_found_along_the_trajectory() -> None:
    from primitives.synthesis.phase import align_phase

    t = np.linspace(0, 1, 90)[:, None]
    trajectory = np.hstack([90 * np.sin(np.pi * t), 40 * t, 3000 + 20 * t])  # a +3000 degree channel too
    for end in (0, 10, 45, 89):
        window = trajectory[max(0, end - 29) : end + 1].copy()
        window[:, 2] -= 3600.0  # ten whole turns away: the same posture
        assert abs(align_phase(trajectory, window) - end) <= 1
    # Frames before the action (the performer held its start pose) align with its beginning.
    held = np.vstack([np.repeat(trajectory[:1], 20, axis=0), trajectory[:5]])
    assert align_phase(trajectory, held) == 4
    with pytest.raises(ValueError, match="same C"):
        align_phase(trajectory, trajectory[:, :2])
