"""A whole motion through the online recognizer: ``primitives.recognize``."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import primitives
from primitives.data.motion import Motion
from primitives.data.synthetic import perform
from primitives.recognize.recognizer import OnlineRecognizer
from primitives.recognize.whole import recognize, recognize_each
from primitives.vocab.vocabulary import Vocabulary, base_label


def test_recognize_is_the_push_loop_frame_by_frame(synthetic_vocab: Vocabulary) -> None:
    motion = perform(seed=5).motion
    result = primitives.recognize(synthetic_vocab, motion)
    online = OnlineRecognizer(synthetic_vocab)
    pushed = [online.push(frame) for frame in motion.values]
    assert list(result.labels) == [base_label(d.label) for d in pushed]
    np.testing.assert_array_equal(result.distances, [d.distance for d in pushed])
    assert [d.label for d in result.decisions] == [d.label for d in pushed]
    assert result.lag_seconds == online.max_lag_seconds and result.fps == synthetic_vocab.manifest.fps
    assert len(result.seconds) == motion.n_frames and (result.seconds > 0).all()


def test_runs_cover_every_frame_and_onsets_come_no_later(synthetic_vocab: Vocabulary) -> None:
    result = recognize(synthetic_vocab, perform(seed=6).motion)
    for onset in (True, False):
        runs = result.runs(onset)
        assert runs[0].start == 0 and runs[-1].stop == len(result.labels)
        assert all(a.stop == b.start and a.label != b.label for a, b in itertools.pairwise(runs))
    # The same actions in the same order; each reported change is moved back, never forward.
    reported, by_onset = result.runs(onset=False), result.runs()
    assert [r.label for r in by_onset] == [r.label for r in reported]
    assert all(o.start <= r.start for o, r in zip(by_onset, reported, strict=True))


def test_a_motion_is_taken_by_channel_name(synthetic_vocab: Vocabulary) -> None:
    motion = perform(seed=7).motion
    order = np.random.default_rng(0).permutation(len(motion.channels))
    shuffled = Motion(motion.values[:, order], tuple(motion.channels[i] for i in order), motion.fps)
    assert list(recognize(synthetic_vocab, shuffled).labels) == list(recognize(synthetic_vocab, motion).labels)
    lacking = Motion(motion.values[:, 1:], tuple(motion.channels[1:]), motion.fps)
    with pytest.raises(ValueError, match=r"motion lacks 1 of the vocabulary's channels"):
        recognize(synthetic_vocab, lacking)
    with pytest.raises(ValueError, match=r"motion must be \(n_frames, \d+\) .* got shape \(10, 3\)"):
        recognize(synthetic_vocab, np.zeros((10, 3)))


def test_recognize_each_decodes_one_description_as_every_decoder_alone(synthetic_vocab: Vocabulary) -> None:
    from primitives.evaluation.decoder_choice import CANDIDATES

    motion = perform(seed=8).motion
    # The majority filter first: the leader is then a later recognizer that carries unit distances.
    vocabs = [synthetic_vocab.with_recognizer(settings) for settings in CANDIDATES.values()]
    together = recognize_each(vocabs, motion)
    for name, vocab, got in zip(CANDIDATES, vocabs, together, strict=True):
        alone = recognize(vocab, motion)
        assert list(got.labels) == list(alone.labels), name
        assert list(got.by_onset) == list(alone.by_onset), name
        np.testing.assert_array_equal(got.distances, alone.distances)
        if alone.novelty is None:
            assert got.novelty is None
        else:
            assert got.novelty is not None
            np.testing.assert_allclose(got.novelty, alone.novelty, rtol=0, atol=1e-12)
        assert got.lag_seconds == alone.lag_seconds
    # The decoders do differ on this motion, so the equality above is not one answer for all.
    assert len({tuple(r.by_onset) for r in together}) > 3


def test_recognize_each_refuses_vocabularies_that_differ_in_more_than_the_decoder(
    synthetic_vocab: Vocabulary,
) -> None:
    from primitives.vocab.manifest import RecognizerSettings

    motion = perform(seed=8).motion
    other = synthetic_vocab.with_recognizer(RecognizerSettings(recognize_neighbors=3))
    with pytest.raises(ValueError, match=r"vocabularies\[1\] differs from vocabularies\[0\] in more than"):
        recognize_each([synthetic_vocab, other], motion)
    with pytest.raises(ValueError, match="vocabularies is empty"):
        recognize_each([], motion)
    follower, leader = OnlineRecognizer(synthetic_vocab), OnlineRecognizer(synthetic_vocab)
    leader.push(motion.values[0])
    leader.push(motion.values[1])
    with pytest.raises(ValueError, match="follow it from the first frame"):
        follower.follow(leader)
