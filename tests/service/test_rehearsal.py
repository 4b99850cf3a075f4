"""The rehearsed decision: when it is due, and that it leaves every live performer's output alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from primitives.data.synthetic import perform
from primitives.vocab.vocabulary import Vocabulary
from service.codec import encode
from service.ingest import Ingest
from service.rehearsal import DecisionClock, Rehearsal
from service.schemas import Frame, layout_id
from service.settings import PipelineSettings


def test_the_clock_expects_each_decision_frame_from_the_performers_pace() -> None:
    clock = DecisionClock(lead=0.002)
    assert clock.next_due() is None
    clock.saw("ann", 10.0, 5)
    assert clock.next_due() is None  # one arrival gives no interval yet
    clock.saw("ann", 10.01, 4)
    assert clock.next_due() == pytest.approx(10.01 + 4 * 0.01)
    # A second performer due sooner comes first; the interval is an average, not the last step.
    clock.saw("bob", 10.0, 3)
    clock.saw("bob", 10.02, 1)
    assert clock.next_due() == pytest.approx(10.04)
    clock.saw("bob", 10.06, 12)
    assert clock.next_due() == pytest.approx(10.05)  # ann's again: bob's is 10.06 + 12 x 0.022
    bob = clock._state["bob"][1]
    assert math.isclose(bob, 0.02 + 0.1 * (0.04 - 0.02))
    clock.forget("ann")
    clock.forget("nobody")
    assert clock.next_due() == pytest.approx(10.06 + 12 * bob)


def test_a_rehearsal_is_due_once_per_expected_frame_and_only_to_an_idle_worker() -> None:
    clock = DecisionClock(lead=0.002, min_idle=0.002, margin=0.0005)
    assert clock.wait(0.0) == 0.2 and not clock.take(0.0)  # no performer yet
    # A frame every 10 ms, a decision every 12 frames: frame 12 (at 1.12 s) is the next to decide.
    for i in range(12):
        clock.saw("ann", 1.0 + i / 100, 12 - i)
    clock.worked(1.1102)
    assert clock.next_due() == pytest.approx(1.12)
    assert clock.wait(1.111) == pytest.approx(0.007)
    assert not clock.take(1.111)  # too early
    assert clock.take(1.1185)  # 1.5 ms ahead, idle 8 ms
    assert not clock.take(1.1186) and clock.wait(1.1186) == 0.2  # once per expected frame
    # The next decision frame (at 1.24 s): the worker worked 1.5 ms before, so it is skipped.
    for i in range(12, 24):
        clock.saw("ann", 1.0 + i / 100, 24 - i)
    clock.worked(1.237)
    assert clock.next_due() == pytest.approx(1.24)
    assert not clock.take(1.2385) and clock.wait(1.2385) == 0.2
    # The next (at 1.36 s) is due within the margin when the worker looks: skipped too.
    for i in range(24, 36):
        clock.saw("ann", 1.0 + i / 100, 36 - i)
    clock.worked(1.351)
    assert not clock.take(1.3598) and clock.wait(1.3598) == 0.2
    # When the expected time has passed, the wait is zero (never negative) until it is taken.
    for i in range(36, 48):
        clock.saw("ann", 1.0 + i / 100, 48 - i)
    assert clock.wait(1.5) == 0.0 and not clock.take(1.5) and clock.wait(1.5) == 0.2
    # A performer that stopped (ann, expected at 1.48 s) does not hold back one that goes on.
    for i in range(12):
        clock.saw("bob", 1.5 + i / 100, 12 - i)
    clock.worked(1.6102)
    assert clock.next_due() == pytest.approx(1.48) and clock.next_due(1.5) == pytest.approx(1.62)
    assert clock.wait(1.611) == pytest.approx(0.007) and clock.take(1.6185)
    with pytest.raises(ValueError, match="lead"):
        DecisionClock(lead=0.0)
    with pytest.raises(ValueError, match="margin"):
        DecisionClock(lead=0.001, margin=0.001)


def _events(vocab: Vocabulary, values: np.ndarray, rehearsal: Rehearsal | None) -> list[tuple[object, ...]]:
    ingest = Ingest(vocab, PipelineSettings())
    lid = layout_id(vocab.channels)
    out: list[tuple[object, ...]] = []
    for seq, row in enumerate(values):
        if rehearsal is not None and seq % 5 == 0:
            assert rehearsal.run()
        frame = Frame(performer="ann", seq=seq, t=seq / vocab.manifest.fps, values=row.tolist(), layout=lid)
        got = ingest.push("ann", encode(frame), defer=True)
        ingest.settle([got])
        assert got.pipeline is not None
        command = got.pipeline.take_command()
        out += [(e.phase, e.label, e.seq, e.start, tuple(e.params)) for e in got.actions]
        if command is not None:
            out.append(("command", command.label, command.t0, command.targets))
    out.append(("frames", ingest.frames, dict(ingest.rejected)))
    return out


def test_rehearsals_change_no_live_event_or_command(synthetic_vocab: Vocabulary) -> None:
    values = perform(seed=21).motion.values[:600]
    rehearsal = Rehearsal(synthetic_vocab, PipelineSettings(), layout_id(synthetic_vocab.channels))
    alone = _events(synthetic_vocab, values, None)
    rehearsed = _events(synthetic_vocab, values, rehearsal)
    assert rehearsed == alone
    assert sum(1 for e in alone if e[0] == "start") >= 3 and any(e[0] == "command" for e in alone)
    # 120 rehearsals, each to a decision, several times over the instance's rows.
    assert rehearsal.count == 120 and rehearsal.restarts >= 2


def test_a_rehearsal_stops_when_interrupted(synthetic_vocab: Vocabulary) -> None:
    rehearsal = Rehearsal(synthetic_vocab, PipelineSettings(), layout_id(synthetic_vocab.channels))
    assert not rehearsal.run(lambda: True)
    assert rehearsal.count == 0
    assert rehearsal.run() and rehearsal.run()
    assert rehearsal.count == 2
