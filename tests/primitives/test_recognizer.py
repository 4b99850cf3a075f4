"""Recognition of new motion: segments, frame-by-frame streams, unknown motion."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.data.synthetic import PROGRAM, perform
from primitives.recognize.recognizer import OnlineRecognizer, classify_segment
from primitives.recognize.streaming import points_together
from primitives.training.trainer import TrainerConfig, train
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary


@pytest.fixture(scope="module")
def vocab() -> Vocabulary:
    p = perform(seed=0)
    return train([p.motion], p.ranges(), TrainerConfig(segmentation="labels"))


def test_segments_of_a_new_performance_are_recognized(vocab: Vocabulary) -> None:
    test = perform(seed=11)
    hits = [
        classify_segment(vocab, test.motion.values[a:b]).label.split("#")[0] == label
        for a, b, label, _, _ in test.actions
    ]
    assert np.mean(hits) > 0.8


def test_stream_decisions_follow_the_performance(vocab: Vocabulary) -> None:
    test = perform(seed=12)
    truth = test.frame_labels()
    rec = OnlineRecognizer(vocab)
    predicted = np.array([rec.push(frame).label.split("#")[0] for frame in test.motion.values])
    assert rec.frames_seen == test.motion.n_frames
    # A causal window lags: a decision is right when it names an action of the last window.
    window = vocab.manifest.window_frames
    labelled = truth != ""  # frames where the performer relaxes between behaviors are no action
    recent = [predicted[t] in set(truth[max(0, t - window) : t + 1]) for t in np.flatnonzero(labelled)]
    assert np.mean(recent) > 0.8
    assert np.mean(predicted[labelled] == truth[labelled]) > 0.4  # 20 actions: chance is about 0.05
    rec.reset()
    assert rec.frames_seen == 0


def test_motion_unlike_any_training_is_unknown() -> None:
    without_waves = tuple((b, r) for b, r in PROGRAM if not b.startswith("wave"))
    p, q = perform(program=without_waves, seed=0), perform(program=without_waves, seed=1)
    vocab = train([p.motion, q.motion], p.ranges(0) + q.ranges(1), TrainerConfig(segmentation="labels"))
    waves = perform(program=(("wave_both", 4),), seed=3)
    rec = OnlineRecognizer(vocab)
    labels = [rec.push(f).label for f in waves.motion.values]
    assert np.mean(np.array(labels[60:]) == UNKNOWN) > 0.5
    known = perform(program=(("punch_left", 4),), seed=3)
    rec = OnlineRecognizer(vocab)
    labels = [rec.push(f).label for f in known.motion.values]
    assert np.mean(np.array(labels[60:]) == UNKNOWN) < 0.2


def test_bad_frames_are_refused(vocab: Vocabulary) -> None:
    rec = OnlineRecognizer(vocab)
    with pytest.raises(ValueError, match=r"frame has shape \(19,\), expected \(20,\)"):
        rec.push(np.zeros(19))
    with pytest.raises(ValueError, match="NaN or infinity"):
        rec.push(np.full(20, np.nan))
    with pytest.raises(ValueError, match=r"frames have shape \(5, 3\), the vocabulary expects \(n_frames, 20\)"):
        classify_segment(vocab, np.zeros((5, 3)))
    rec.push(np.zeros(20))  # still working after the refusals
    assert rec.frames_seen == 1


def test_a_decisions_embedding_is_projected_once_when_first_read(
    vocab: Vocabulary, monkeypatch: pytest.MonkeyPatch
) -> None:
    from primitives.recognize.recognizer import assign
    from primitives.vocab.runtime import Runtime

    motion = perform(seed=3).motion
    feats = vocab.frame_features(motion.values[:400])
    length = vocab.manifest.window_frames
    reduced = vocab.window_points(feats, np.arange(length - 1, 400, 40), length)
    expected = vocab.runtime.project(reduced)
    calls = []
    project = Runtime.project
    monkeypatch.setattr(Runtime, "project", lambda self, r: calls.append(1) or project(self, r))
    decisions = assign(vocab, reduced)
    assert calls == []  # deciding does not project
    assert np.array_equal(decisions[2].embedding, expected[2])
    assert all(np.array_equal(d.embedding, e) for d, e in zip(decisions, expected, strict=True))
    assert calls == [1]  # every point of the call, in one projection
    # A recognizer's reported decision carries the newest window's embedding (projected by the
    # compiled kernel, equal to the batch projection to rounding; its geodesics are float32).
    rec = OnlineRecognizer(vocab)
    for frame in motion.values[: rec.every * -(-length // rec.every)]:  # ends on a decision's frame
        decision = rec.push(frame)
    want = vocab.runtime.project(rec._window.points())[0]
    np.testing.assert_allclose(decision.embedding, want, rtol=1e-6, atol=1e-9)


def test_per_unit_distances_are_each_units_nearest_reference_point(vocab: Vocabulary) -> None:
    from primitives.recognize.recognizer import assign
    from primitives.vocab.runtime import Reference

    test = perform(seed=13).motion
    ends = np.arange(vocab.manifest.window_frames, test.n_frames, 97)
    reduced = vocab.window_points(vocab.frame_features(test.values), ends, vocab.manifest.window_frames)
    decisions = assign(vocab, reduced, stream=True, per_unit=True)
    reference = vocab.runtime.reference(stream=True)
    body = np.hstack(reduced)
    d = np.sqrt(((body[:, None, :] - reference.points[None, :, :]) ** 2).sum(axis=2)) / reference.unknown_distance
    for row, decision in enumerate(decisions):
        assert decision.unit_distances is not None
        want = [d[row, reference.units == u].min() for u in range(vocab.n_units)]
        np.testing.assert_allclose(decision.unit_distances, want, rtol=1e-6, atol=1e-9)
        assert decision.unit_distances.min() == pytest.approx(decision.distance, rel=1e-6)
    assert all(d.unit_distances is None for d in assign(vocab, reduced, stream=True))
    # A unit without reference points is infinitely far; d2 of the wrong width is refused.
    sparse = Reference.of(np.zeros((3, 2)), np.array([2, 0, 2]), 1.0)
    got = sparse.nearest_by_unit(np.array([[4.0, 1.0, 9.0]]), 4)
    np.testing.assert_array_equal(got, [[1.0, np.inf, 4.0, np.inf]])
    with pytest.raises(ValueError, match=r"d2 must be \(m, 3\)"):
        sparse.nearest_by_unit(np.zeros((1, 2)), 4)


def test_the_evidence_decoder_streams_like_the_others(vocab: Vocabulary) -> None:
    from primitives.vocab.manifest import RecognizerSettings

    test = perform(seed=12)
    truth = test.frame_labels()
    rec = OnlineRecognizer(vocab.with_recognizer(RecognizerSettings(decoder="evidence", switch_cost=1.0)))
    predicted = np.array([rec.push(frame).label.split("#")[0] for frame in test.motion.values])
    labelled = truth != ""
    assert np.mean(predicted[labelled] == truth[labelled]) > 0.4
    assert rec.max_lag_seconds == pytest.approx(7 * rec.every / vocab.manifest.fps)
    # Each unit's distance comes from the compiled pass, equal to the batch path's.
    from primitives.recognize.recognizer import assign

    rec.reset()
    for t, frame in enumerate(test.motion.values[:600]):
        decision = rec.push(frame)
        if (t + 1) % (5 * rec.every) == 0:  # a decision was made with this frame
            batch = assign(vocab, rec._window.points(), stream=True, per_unit=True)[0]
            assert decision.unit_distances is not None and batch.unit_distances is not None
            np.testing.assert_allclose(decision.unit_distances, batch.unit_distances, rtol=1e-9, atol=1e-9)


def test_frames_in_blocks_are_decided_as_one_by_one(vocab: Vocabulary) -> None:
    values = perform(seed=13).motion.values[:700]
    one = OnlineRecognizer(vocab)
    expected = [(d.label, d.unit, d.distance) for d in map(one.push, values)]
    blocks = OnlineRecognizer(vocab)
    got: list[tuple[str, int, float]] = []
    rng = np.random.default_rng(0)
    i = 0
    while i < len(values):
        # Blocks that end at the next decision, before it, and (sometimes) run past several.
        due = blocks.frames_to_decision
        k = int(rng.choice([due, max(1, due - 1), due + 2 * blocks.every, 1]))
        block = values[i : i + k]
        decision = blocks.extend(block)
        got += [expected[i + j] for j in range(len(block) - 1)] + [(decision.label, decision.unit, decision.distance)]
        assert blocks.frames_seen == i + len(block)
        i += len(block)
    assert [g[:2] for g in got] == [e[:2] for e in expected]
    np.testing.assert_allclose([g[2] for g in got], [e[2] for e in expected], rtol=1e-9)
    assert blocks.onset_frames_ago == one.onset_frames_ago


def test_checked_blocks_are_kept_as_handed_over_and_decided_the_same(vocab: Vocabulary) -> None:
    values = perform(seed=14).motion.values[:300]
    plain, handed = OnlineRecognizer(vocab), OnlineRecognizer(vocab)
    for start in range(0, len(values), 12):
        block = np.array(values[start : start + 12])
        a, b = plain.extend(block), handed.extend(block, checked=True)
        assert (a.label, a.unit, a.distance) == (b.label, b.unit, b.distance)
    with pytest.raises(ValueError, match="float64"):
        handed.extend(values[:3].astype(np.float32), checked=True)
    with pytest.raises(ValueError, match=r"frames have shape \(3, 19\), expected \(n_frames >= 1, 20\)"):
        handed.extend(np.zeros((3, 19)), checked=True)
    with pytest.raises(ValueError, match=r"expected \(n_frames >= 1, 20\)"):
        handed.extend(np.zeros((0, 20)), checked=True)
    assert handed.frames_seen == len(values)


def test_bad_blocks_are_refused(vocab: Vocabulary) -> None:
    rec = OnlineRecognizer(vocab)
    assert rec.current is None and rec.frames_to_decision == 1
    with pytest.raises(ValueError, match=r"frames have shape \(3, 19\), expected \(n_frames, 20\)"):
        rec.extend(np.zeros((3, 19)))
    with pytest.raises(ValueError, match="no frame"):
        rec.extend(np.zeros((0, 20)))
    bad = np.zeros((4, 20))
    bad[2, 5] = np.inf
    with pytest.raises(ValueError, match="NaN or infinity"):
        rec.extend(bad)
    assert rec.frames_seen == 0
    rec.extend(np.zeros((2, 20)))
    assert rec.frames_seen == 2 and rec.current is not None
    assert rec.frames_to_decision == rec.every - 2 % rec.every


def test_recognizers_decided_together_decide_as_each_alone(vocab: Vocabulary, monkeypatch: pytest.MonkeyPatch) -> None:
    from primitives.recognize import recognizer
    from primitives.recognize.recognizer import TOGETHER_FROM, extend_together

    stacked: list[int] = []  # the sizes of the rounds decided in one stack of products

    def counted(encoders):  # type: ignore[no-untyped-def]
        stacked.append(len(encoders))
        return points_together(encoders)

    monkeypatch.setattr(recognizer, "points_together", counted)
    # Enough streams that a round holds sometimes fewer, sometimes more than TOGETHER_FROM due.
    streams = [perform(seed=20 + i).motion.values[:700] for i in range(TOGETHER_FROM + 3)]
    alone = [OnlineRecognizer(vocab) for _ in streams]
    together = [OnlineRecognizer(vocab) for _ in streams]
    at = [0] * len(streams)
    rng = np.random.default_rng(4)
    while min(at) < 400:
        # Mostly blocks that end at a decision (decided together), some that do not.
        blocks = []
        for i, rec in enumerate(together):
            k = rec.frames_to_decision if rng.random() < 0.8 else int(rng.integers(1, 30))
            blocks.append(streams[i][at[i] : at[i] + k])
        expected = [rec.extend(b) for rec, b in zip(alone, blocks, strict=True)]
        got = extend_together(together, blocks)
        for e, g in zip(expected, got, strict=True):
            assert (g.label, g.unit) == (e.label, e.unit)
            assert g.distance == pytest.approx(e.distance, rel=1e-9)
            np.testing.assert_allclose(g.embedding, e.embedding, rtol=1e-7, atol=1e-9)
        at = [a + len(b) for a, b in zip(at, blocks, strict=True)]
    assert [r.frames_seen for r in together] == [r.frames_seen for r in alone]
    assert stacked and min(stacked) >= TOGETHER_FROM  # the stacked path ran, and only for many
    with pytest.raises(ValueError, match="more than once"):
        extend_together([together[0], together[0]], [streams[0][:1], streams[0][:1]])
    with pytest.raises(ValueError, match="2 recognizers for 1 blocks"):
        extend_together(together[:2], [streams[0][:1]])
