"""Ingest without a network: payloads to pipeline events, channel layouts, rejections counted."""

from __future__ import annotations

import numpy as np

from primitives.data.synthetic import perform
from primitives.vocab.vocabulary import Vocabulary
from service.codec import encode
from service.ingest import Ingest
from service.schemas import Frame, layout_id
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
