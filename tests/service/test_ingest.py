"""Ingest without a network: payloads to pipeline events, channel layouts, rejections counted."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.data.synthetic import perform
from primitives.recognize.recognizer import OnlineRecognizer
from primitives.vocab.vocabulary import Vocabulary
from service.codec import encode
from service.ingest import Accepted, Ingest
from service.schemas import ActionEvent, Frame, layout_id
from service.settings import PipelineSettings


def _frame(vocab: Vocabulary, seq: int, values: np.ndarray, **kw: object) -> bytes:
    fields: dict[str, object] = {"performer": "ann", "seq": seq, "t": seq / 60.0, "values": values.tolist()}
    fields |= kw
    if "channels" not in fields:
        fields.setdefault("layout", layout_id(vocab.channels))
    return encode(Frame(**fields))  # type: ignore[arg-type]


def test_frames_by_layout_or_by_channel_names_give_the_same_events(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    values = perform(seed=3).motion.values[:240]
    by_layout, by_names = Ingest(vocab, PipelineSettings()), Ingest(vocab, PipelineSettings())
    order = np.random.default_rng(0).permutation(len(vocab.channels))
    shuffled = [vocab.channels[i] for i in order]
    labels_a, labels_b = [], []
    for seq, row in enumerate(values):
        a = by_layout.push("ann", _frame(vocab, seq, row))
        # Channel names on the first frame only; then the layout id of those names.
        named = {"channels": shuffled} if seq == 0 else {"layout": layout_id(shuffled)}
        b = by_names.push("ann", _frame(vocab, seq, row[order], **named))
        labels_a += [e.label for e in a.actions]
        labels_b += [e.label for e in b.actions]
        assert not a.errors and not b.errors
    assert labels_a and labels_a == labels_b
    assert by_layout.frames == by_names.frames == len(values) and len(by_names.layouts) == 2


def test_every_rejection_is_counted_by_reason_and_performer(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings())
    row = np.zeros(len(vocab.channels))
    cases = {
        "malformed": b"\x00not msgpack",
        "schema": _frame(vocab, 0, row, performer="bob"),  # names another performer than its key
        "layout": _frame(vocab, 0, row, layout="0123456789abcdef"),
        "channels": _frame(vocab, 0, row[:-1]),
    }
    for reason, payload in cases.items():
        got = ingest.push("ann", payload)
        assert got.pipeline is None and [e.reason for e in got.errors] == [reason]
    assert ingest.frames == 0 and not ingest.pipelines
    assert dict(ingest.rejected) == dict.fromkeys(cases, 1)
    assert dict(ingest.rejected_by["ann"]) == dict.fromkeys(cases, 1)
    assert ingest.performer_counts()["ann"] == {f"rejected_{r}": 1 for r in cases}
    good = ingest.push("ann", _frame(vocab, 0, row))
    assert good.pipeline is not None and ingest.performer_counts()["ann"]["frames"] == 1


def test_huge_angles_and_bad_ids_are_rejected_with_a_reason_never_internally(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings())
    values = perform(seed=3).motion.values[:120]
    for seq, row in enumerate(values[:60]):
        assert not ingest.push("ann", _frame(vocab, seq, row)).errors
    # Finite but far beyond any joint angle: it would overflow the Kalman filter.
    got = ingest.push("ann", _frame(vocab, 60, np.full(len(vocab.channels), 1e308)))
    assert [e.reason for e in got.errors] == ["out_of_range"] and "max_abs_angle" in got.errors[0].detail
    for bad in ("x" * 65, "x" * 10_000, "é", "a b", ""):
        got = ingest.push(bad, _frame(vocab, 0, values[0]))
        assert [e.reason for e in got.errors] == ["schema"] and got.errors[0].performer is None
    assert ingest.rejected == {"out_of_range": 1, "schema": 5}
    # The performer goes on as if the bad frames had not come.
    clean = Ingest(vocab, PipelineSettings())
    labels, expected = [], []
    for seq, row in enumerate(values):
        events = [(e.label, e.seq) for e in clean.push("ann", _frame(vocab, seq, row)).actions]
        if seq >= 60:
            expected += events
            labels += [(e.label, e.seq) for e in ingest.push("ann", _frame(vocab, seq, row)).actions]
    assert labels == expected and ingest.pipelines["ann"].counts == clean.pipelines["ann"].counts


def test_status_reads_while_new_performers_arrive_never_fail(synthetic_vocab: Vocabulary) -> None:
    import threading

    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings())
    row = np.zeros(len(vocab.channels))
    done = threading.Event()
    failures: list[BaseException] = []

    def read() -> None:
        while not done.is_set():
            try:
                ingest.performer_counts()
                ingest.totals()
            except BaseException as error:  # the status query thread must never see one
                failures.append(error)

    reader = threading.Thread(target=read)
    reader.start()
    for i in range(400):
        ingest.push(f"p{i}", _frame(vocab, 0, row, performer=f"p{i}"))
        ingest.push(f"p{i}", b"\x00bad")  # a new per-performer rejection counter as well
    done.set()
    reader.join()
    assert not failures and len(ingest.performer_counts()) == 400


def test_layouts_and_per_performer_counters_are_bounded(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings(), max_layouts=3, max_tracked=5)
    row = np.zeros(len(vocab.channels))
    names = list(vocab.channels)
    for i in range(4):
        # A layout of its own per frame: the vocabulary's channels and one extra name.
        got = ingest.push("ann", _frame(vocab, i, np.append(row, 0.0), channels=[*names, f"extra{i}"]))
        assert [e.reason for e in got.errors] == ([] if i < 2 else ["layout"])
    assert len(ingest.layouts) == 3 and "max_layouts 3" in got.errors[0].detail
    for i in range(20):
        ingest.push(f"p{i}", b"\x00bad")
    assert ingest.rejected["malformed"] == 20  # every rejection in the totals
    assert len(ingest.rejected_by) == 5  # a few one by one
    # Eviction forgets the silent ones: nothing per performer is left.
    for name in ingest.idle(max(ingest.last_seen.values()) + 2.0, 1.0):
        ingest.evict(name)
    assert not ingest.last_seen and not ingest.rejected_by and ingest.rejected["malformed"] == 20


def test_a_sender_that_filled_the_layout_table_frees_it_when_evicted(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings(), max_layouts=8, layouts_per_performer=2)
    row = np.zeros(len(vocab.channels))
    rng = np.random.default_rng(1)

    def shuffled(performer: str, seq: int) -> Accepted:
        order = rng.permutation(len(vocab.channels))
        channels = [vocab.channels[i] for i in order]
        return ingest.push(performer, _frame(vocab, seq, row[order], performer=performer, channels=channels))

    # One performer id holds two layouts at most: its oldest is let go for each new one.
    for seq in range(10):
        assert not shuffled("flood", seq).errors
    assert len(ingest.layouts) == 3 and len(ingest.layouts.owners.held("flood")) == 2
    # Many ids from one sender fill the table; a newcomer is refused while they are live ...
    for i in range(7):
        shuffled(f"flood{i}", 0)
    assert len(ingest.layouts) == 8
    assert [e.reason for e in shuffled("newcomer", 0).errors] == ["layout"]
    # ... and accepted once they were evicted for their silence; the vocabulary's own stays.
    for name in ingest.idle(max(ingest.last_seen.values()) + 2.0, 1.0):
        ingest.evict(name)
    assert len(ingest.layouts) == 1 and ingest.layouts.own in ingest.layouts._orders
    assert not shuffled("newcomer", 0).errors and len(ingest.layouts) == 2


def test_a_full_layout_table_lets_go_of_silent_performers_layouts_before_their_eviction(
    synthetic_vocab: Vocabulary,
) -> None:
    """However many ids a sender used to fill the table, a newcomer is taken once they have been
    silent ``idle_seconds``, without waiting for their eviction (which goes a few per round)."""
    import time

    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings(), max_layouts=6, layouts_per_performer=1, idle_seconds=0.2)
    row = np.zeros(len(vocab.channels))
    rng = np.random.default_rng(3)

    def shuffled(performer: str) -> Accepted:
        order = rng.permutation(len(vocab.channels))
        channels = [vocab.channels[i] for i in order]
        return ingest.push(performer, _frame(vocab, 0, row[order], performer=performer, channels=channels))

    for i in range(12):
        shuffled(f"flood{i}")
    assert len(ingest.layouts) == 6 and [e.reason for e in shuffled("newcomer").errors] == ["layout"]
    time.sleep(0.35)
    assert not shuffled("newcomer").errors and "flood0" in ingest.last_seen  # not evicted, yet freed


def test_a_layout_two_performers_use_stays_until_both_are_gone(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings())
    row = np.zeros(len(vocab.channels))
    order = np.random.default_rng(2).permutation(len(vocab.channels))
    channels = [vocab.channels[i] for i in order]
    lid = layout_id(channels)
    assert not ingest.push("ann", _frame(vocab, 0, row[order], channels=channels)).errors
    assert not ingest.push("bob", _frame(vocab, 0, row[order], performer="bob", layout=lid)).errors
    ingest.evict("ann")
    assert not ingest.push("bob", _frame(vocab, 1, row[order], performer="bob", layout=lid)).errors
    ingest.evict("bob")
    assert [e.reason for e in ingest.push("cy", _frame(vocab, 0, row, performer="cy", layout=lid)).errors] == ["layout"]


def test_eviction_ends_the_open_action_and_folds_the_counts(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings())
    values = perform(seed=4).motion.values[:200]
    starts = 0
    for seq, row in enumerate(values):
        starts += sum(e.phase == "start" for e in ingest.push("ann", _frame(vocab, seq, row)).actions)
    ingest.push("ann", b"\x00bad")
    assert starts >= 1 and ingest.idle(ingest.last_seen["ann"] + 0.5, 1.0) == []
    assert ingest.idle(ingest.last_seen["ann"] + 2.0, 1.0) == ["ann"]
    events = ingest.evict("ann")
    assert [getattr(e, "phase", None) for e in events if getattr(e, "kind", "") == "action"] == ["end"]
    assert not ingest.pipelines and "ann" not in ingest.rejected_by and ingest.evicted == 1
    assert ingest.retired["frames"] == len(values) and ingest.frames == len(values)
    assert ingest.rejected["malformed"] == 1 and ingest.performer_names() == []
    # Back after eviction: a new pipeline, counted from zero.
    assert ingest.push("ann", _frame(vocab, 0, values[0])).pipeline is not None
    assert ingest.performer_counts()["ann"]["frames"] == 1


def test_decisions_made_together_in_rounds_equal_one_frame_at_a_time(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    names = [f"p{i}" for i in range(5)]
    streams = {n: perform(seed=30 + i).motion.values[:300] for i, n in enumerate(names)}
    # Each performer's frames in its own order: one drops a frame, one sends two swapped.
    orders = {n: list(range(300)) for n in names}
    del orders["p1"][100]
    orders["p2"][50], orders["p2"][51] = 51, 50

    def payload(name: str, seq: int) -> bytes:
        return _frame(vocab, seq, streams[name][seq], performer=name)

    alone, rounds = Ingest(vocab, PipelineSettings()), Ingest(vocab, PipelineSettings())
    events: dict[str, dict[str, list[tuple[str, str, int, float]]]] = {"alone": {}, "rounds": {}}

    def record(kind: str, name: str, got: Accepted) -> None:
        mine = events[kind].setdefault(name, [])
        mine += [(e.phase, e.label, e.seq, e.start) for e in got.actions]
        mine += [(m.kind, getattr(m, "phase", ""), 0, 0.0) for m in got.others]

    for step in range(300):
        # Performers take part in a round at their own phases (p3 every other step).
        active = [n for n in names if step < len(orders[n]) and (n != "p3" or step % 2 == 0)]
        for n in active:
            record("alone", n, alone.push(n, payload(n, orders[n][step])))
        taken = {n: rounds.push(n, payload(n, orders[n][step]), defer=True) for n in active}
        rounds.settle(list(taken.values()))
        for n, got in taken.items():
            assert got.pipeline is not None and not got.pipeline.due
            record("rounds", n, got)
    for n in names:
        tail_alone, tail_rounds = alone.pipelines[n].flush(), rounds.pipelines[n].flush()
        assert [m.model_dump() for m in tail_alone] == [m.model_dump() for m in tail_rounds]
    assert events["rounds"] == events["alone"]
    assert sum(len(v) for v in events["alone"].values()) > 20
    assert rounds.performer_counts() == alone.performer_counts()


def test_a_decision_left_due_is_made_by_the_next_frame(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    every = OnlineRecognizer(vocab).every
    values = perform(seed=3).motion.values[: 20 * every]  # the last frame is due for a decision
    alone, deferred = Ingest(vocab, PipelineSettings()), Ingest(vocab, PipelineSettings())
    a_labels, d_labels = [], []
    for seq, row in enumerate(values):
        a_labels += [e.label for e in alone.push("ann", _frame(vocab, seq, row)).actions]
        got = deferred.push("ann", _frame(vocab, seq, row), defer=True)  # never settled
        d_labels += [e.label for e in got.actions]
    pipeline = deferred.pipelines["ann"]
    assert pipeline.due  # the last frame was due for a decision
    with pytest.raises(RuntimeError, match="a decision is due"):
        pipeline.take_command()
    d_labels += [e.label for e in pipeline.settle() if isinstance(e, ActionEvent)]
    assert d_labels == a_labels and not pipeline.due
