"""A performer's pipeline: action events placed at the decoder's boundaries."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.data.synthetic import perform
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary
from service.pipeline import PerformerPipeline
from service.schemas import ActionEvent
from service.settings import PipelineSettings


@pytest.mark.parametrize("decoder", ["majority", "hysteresis"])
def test_action_events_start_at_the_decoders_onset_not_at_the_report(synthetic_vocab: Vocabulary, decoder: str) -> None:
    vocab = synthetic_vocab.with_recognizer(RecognizerSettings(decoder=decoder, min_decisions=3))
    performance = perform(seed=23)
    motion = performance.motion
    pipeline = PerformerPipeline(vocab, "p", PipelineSettings())
    events: list[ActionEvent] = []
    for seq, row in enumerate(motion.values):
        out, errors = pipeline.push(seq, seq / motion.fps, row)
        assert not errors
        events += [e for e in out if isinstance(e, ActionEvent)]
    events += [e for e in pipeline.flush() if isinstance(e, ActionEvent)]
    starts = [e for e in events if e.phase == "start"]
    ends = [e for e in events if e.phase == "end"]
    assert len(starts) > 5 and len(ends) == len(starts)
    recognizer = pipeline.recognizer
    lag = round(recognizer.max_lag_seconds * motion.fps) + recognizer.every
    for event in starts:
        assert event.start_seq is not None and 0 <= event.seq - event.start_seq <= lag
        assert event.start == pytest.approx(event.start_seq / motion.fps)
    # One action ends where the next begins; starts never go back in time.
    for end, nxt in zip(ends[:-1], starts[1:], strict=True):
        assert end.end == pytest.approx(nxt.start) and end.seq == nxt.seq
    onsets = [e.start_seq for e in starts if e.start_seq is not None]
    assert onsets == sorted(onsets)
    # The onsets lie nearer the performance's true action starts than the reports do.
    truth = np.array([a.start for a in performance.actions[1:]])

    def error(frames: list[int]) -> float:
        return float(np.mean([np.min(np.abs(np.array(frames) - t)) for t in truth]))

    reported = error([e.seq for e in starts])
    assert error(onsets) < reported
