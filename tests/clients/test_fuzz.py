"""The hostile corpus: every kind gets exactly the reason it declares, from the service's own ingest."""

from __future__ import annotations

import pytest

from clients.fuzz import KINDS, hostile_messages
from primitives.vocab.vocabulary import Vocabulary
from service.ingest import Ingest
from service.settings import PipelineSettings


def test_every_kind_is_rejected_with_its_reason(synthetic_vocab: Vocabulary) -> None:
    ingest = Ingest(synthetic_vocab, PipelineSettings())
    messages = list(hostile_messages(list(synthetic_vocab.channels), 3 * len(KINDS), seed=1))
    assert {m.kind for m in messages} == set(KINDS) and len(KINDS) >= 25
    for message in messages:
        got = ingest.push(message.performer, message.payload)
        assert got.pipeline is None, message.kind
        assert [e.reason for e in got.errors] == [message.reason], message.kind
    assert ingest.frames == 0 and "internal" not in ingest.rejected
    with pytest.raises(ValueError, match="kinds: unknown"):
        next(hostile_messages(["a"], 1, kinds=["nope"]))
