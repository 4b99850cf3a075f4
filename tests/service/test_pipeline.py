"""A performer's pipeline: action events placed at the decoder's boundaries."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from primitives.data.labels import LabelRow
from primitives.data.loading import LabeledData
from primitives.data.synthetic import perform
from primitives.evaluation.contract import evaluate_vocabulary
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary, base_label
from service.pipeline import PerformerPipeline
from service.schemas import ActionEvent
from service.settings import PipelineSettings


def _streamed_events(pipeline: PerformerPipeline, values: np.ndarray, fps: float) -> list[ActionEvent]:
    """Every action event of ``values`` pushed frame by frame (no frame refused), and of the flush."""
    events: list[ActionEvent] = []
    for seq, row in enumerate(values):
        out, errors = pipeline.push(seq, seq / fps, row)
        assert not errors
        events += [e for e in out if isinstance(e, ActionEvent)]
    return events + [e for e in pipeline.flush() if isinstance(e, ActionEvent)]


@pytest.mark.parametrize("decoder", ["majority", "hysteresis", "evidence"])
def test_action_events_start_at_the_decoders_onset_not_at_the_report(synthetic_vocab: Vocabulary, decoder: str) -> None:
    vocab = synthetic_vocab.with_recognizer(RecognizerSettings(decoder=decoder, min_decisions=3))
    performance = perform(seed=23)
    motion = performance.motion
    pipeline = PerformerPipeline(vocab, "p", PipelineSettings())
    events = _streamed_events(pipeline, motion.values, motion.fps)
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
    # An end event is its start's action: the same unit, start and parameters.
    for start, end in zip(starts, ends, strict=True):
        same = ("unit", "start", "start_seq", "params")
        assert [getattr(end, f) for f in same] == [getattr(start, f) for f in same]
    assert any(start.params for start in starts)
    onsets = [e.start_seq for e in starts if e.start_seq is not None]
    assert onsets == sorted(onsets)
    # The onsets lie nearer the performance's true action starts than the reports do.
    truth = np.array([a.start for a in performance.actions[1:]])

    def error(frames: list[int]) -> float:
        return float(np.mean([np.min(np.abs(np.array(frames) - t)) for t in truth]))

    reported = error([e.seq for e in starts])
    assert error(onsets) < reported

    # evaluate --stream scores the same boundaries: its by-onset accuracy is the events'.
    by_events = np.full(motion.n_frames, "", dtype=object)
    for event, nxt in zip(starts, [*starts[1:], None], strict=True):
        by_events[event.start_seq : nxt.start_seq if nxt is not None else None] = base_label(event.label)
    truth = np.full(motion.n_frames, "", dtype=object)
    for action in performance.actions:
        truth[action.start : action.stop] = action.action
    rows = [LabelRow(Path("test"), r.label or "", r.start, r.stop, i, "g") for i, r in enumerate(performance.ranges())]
    scored = evaluate_vocabulary(vocab, LabeledData([motion], performance.ranges(), rows), stream=True)
    known = np.isin(truth, vocab.manifest.labels)
    assert scored["accuracy_known_by_onset"] == pytest.approx(float(np.mean(by_events[known] == truth[known])))
    assert scored["accuracy_known_by_onset"] != scored["accuracy_known"]


def _final_segments(events: list[ActionEvent]) -> list[tuple[int, str, int]]:
    """(start_seq, label, unit) of each segment as a subscriber finally has it: a start or revise
    event places a segment from its frame, a revise withdrawing whatever was published from there on."""
    segments: list[tuple[int, str, int]] = []
    for event in events:
        assert event.start_seq is not None
        if event.phase == "end":
            continue
        if event.phase == "revise":
            segments = [s for s in segments if s[0] < event.start_seq]
        segments = [s for s in segments if s[0] != event.start_seq]
        segments.append((event.start_seq, base_label(event.label), event.unit))
    return segments


def _events_timeline(events: list[ActionEvent], n_frames: int) -> np.ndarray:
    """Each frame's label as a subscriber rebuilds it from the events (:func:`_final_segments`)."""
    starts = _final_segments(events)
    out = np.full(n_frames, "", dtype=object)
    for (start, label, _), (stop, _, _) in zip(starts, [*starts[1:], (n_frames, "", -1)], strict=True):
        out[start:stop] = label
    return out


@pytest.mark.parametrize("cost", [1.0, 4.0])
def test_revise_events_give_the_segments_as_the_decoder_finally_places_them(
    synthetic_vocab: Vocabulary, cost: float
) -> None:
    from primitives.recognize.whole import recognize

    vocab = synthetic_vocab.with_recognizer(RecognizerSettings(decoder="segments", switch_cost=cost))
    motion = perform(seed=23).motion
    pipeline = PerformerPipeline(vocab, "p", PipelineSettings())
    events = _streamed_events(pipeline, motion.values, motion.fps)
    revisions = [e for e in events if e.phase == "revise"]
    assert revisions and pipeline.counts["revisions"] == len(revisions)
    # A revision reaches back at most the lag, or (the first of a frame's) to the start of the
    # action it goes on with, as published before.
    lag = round(vocab.recognizer.revision_seconds * motion.fps) + 2 * pipeline.recognizer.every
    published: set[int] = set()
    for i, event in enumerate(events):
        assert event.start_seq is not None and event.start_seq <= event.seq
        if event.phase == "revise" and event.seq - event.start_seq > lag:
            first_of_frame = i == 0 or events[i - 1].phase != "revise" or events[i - 1].seq != event.seq
            assert first_of_frame and event.start_seq in published, event
        published.add(event.start_seq)
    # The subscriber's timeline is the one evaluate --stream scores (by onset), frame for frame.
    seen = recognize(vocab, motion)
    np.testing.assert_array_equal(_events_timeline(events, motion.n_frames).astype(str), seen.by_onset)
    # The revisions change frames: the events' segments are not the reports'.
    assert (seen.by_onset != seen.labels).any()


@pytest.mark.mocap
def test_a_vocabulary_whose_novelty_source_decides_unknown_streams_as_evaluate_scores_it() -> None:
    """Positions name the action, rotations decide unknown: the pipeline's start events give the
    frames that evaluate --stream scores by onset (the service runs what was measured)."""
    from primitives.data.loading import load_labeled
    from primitives.recognize.whole import recognize
    from primitives.training.trainer import TrainerConfig, train
    from tests.conftest import CMU, need

    data = load_labeled(need(CMU) / "segments.csv")
    some = [r for r in data.ranges if r.motion in (0, 1)][:8]
    config = TrainerConfig(features="positions", clustering="ward", novelty_features="rotations", behavior_iterations=0)
    vocab = train(data.motions, some, config)
    assert vocab.novelty_source is not None
    motion = data.motions[3]
    values = motion.values[:3000]
    pipeline = PerformerPipeline(vocab, "p", PipelineSettings())
    events = _streamed_events(pipeline, values, motion.fps)
    starts = [e for e in events if e.phase == "start"]
    assert len(starts) > 3 and any(base_label(e.label) == "unknown" for e in starts)
    timeline = _events_timeline(events, len(values))
    first = starts[0].start_seq
    assert first is not None
    by_onset = recognize(vocab, values).by_onset
    assert list(timeline[first:]) == [base_label(str(label)) for label in by_onset[first:]]


@pytest.mark.mocap
def test_a_vocabulary_of_bvh_files_streams_as_recognize_decides(tmp_path: Path) -> None:
    """CMU trials written as BVH, positions posed on the files' own skeleton: the pipeline's
    start events give the frames recognize() places by onset, after the vocabulary's file."""
    from primitives.data.io.bvh import read_bvh
    from primitives.data.loading import load_labeled
    from primitives.kinematics import CANONICAL
    from primitives.recognize.whole import recognize
    from primitives.training.trainer import TrainerConfig, train
    from tests.conftest import CMU, channels_of, need, write_bvh

    data = load_labeled(need(CMU) / "segments.csv")
    channels = channels_of(CANONICAL)
    motions = [
        read_bvh(write_bvh(tmp_path / f"{i}.bvh", CANONICAL, channels, data.motions[i].select(channels).values))
        for i in (0, 3)
    ]
    some = [r for r in data.ranges if r.motion == 0][:6]
    trained = train(motions[:1], some, TrainerConfig(features="positions", clustering="ward", behavior_iterations=0))
    vocab = Vocabulary.load(trained.save(tmp_path / "bvh.vocab"))
    assert vocab.manifest.skeleton is not None
    values = motions[1].values[:2400]
    events = _streamed_events(PerformerPipeline(vocab, "p", PipelineSettings()), values, motions[1].fps)
    starts = [e for e in events if e.phase == "start"]
    assert len(starts) > 2
    timeline = _events_timeline(events, len(values))
    first = starts[0].start_seq
    assert first is not None
    by_onset = recognize(vocab, values).by_onset
    assert list(timeline[first:]) == [base_label(str(label)) for label in by_onset[first:]]


@pytest.mark.parametrize("cost", [1.0, 4.0])
def test_with_revisions_behaviors_follow_the_final_segments(synthetic_vocab: Vocabulary, cost: float) -> None:
    from service.matching import BehaviorMatcher
    from service.schemas import BehaviorEvent

    vocab = synthetic_vocab.with_recognizer(RecognizerSettings(decoder="segments", switch_cost=cost))
    motion = perform(seed=23).motion
    pipeline = PerformerPipeline(vocab, "p", PipelineSettings())
    events: list[object] = []
    for seq, row in enumerate(motion.values):
        out, errors = pipeline.push(seq, seq / motion.fps, row)
        assert not errors
        events += out
    events += pipeline.flush()
    actions = [e for e in events if isinstance(e, ActionEvent)]
    behaviors = [e for e in events if isinstance(e, BehaviorEvent)]
    assert any(e.phase == "revise" for e in actions) and any(e.phase == "start" for e in behaviors)
    # The behavior events are the matcher's over the segments the action events finally give
    # (each segment's unit as its last start or revise event says), not over every start.
    matcher = BehaviorMatcher(vocab.behaviors)
    final = _final_segments(actions)
    expected = [(m.phase, m.behavior.id) for _, _, unit in final for m in matcher.push(unit)]
    expected += [(m.phase, m.behavior.id) for m in matcher.push(-1)]
    assert [(e.phase, e.behavior) for e in behaviors] == expected
    starts = [unit for e in actions if e.phase == "start" for unit in [e.unit]]
    assert len(starts) > len(final)  # some starts were withdrawn: the two sequences differ
    # A behavior starts when its first action began, not when the segment became final.
    fps = motion.fps
    began = {start / fps for start, _, _ in final}
    assert all(min(abs(e.start - b) for b in began) < 1e-9 for e in behaviors if e.phase == "start")
