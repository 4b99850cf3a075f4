"""Decoders of the window decisions: the majority filter and the hysteresis decoder."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from primitives.evaluation.segmental import runs
from primitives.recognize.decision import Decision
from primitives.recognize.decoding import HysteresisDecoder, MajorityDecoder


def _decision(label: str) -> Decision:
    return Decision(label, ord(label[0]) % 7, 1.0, 0.5, np.zeros(2))


@given(st.lists(st.sampled_from(["a", "b", "c", "unknown"]), min_size=1, max_size=200), st.integers(1, 6))
def test_the_hysteresis_decoder_never_changes_faster_than_its_minimum(labels: list[str], m: int) -> None:
    decoder = HysteresisDecoder(m)
    out = [decoder.push(_decision(label)).label for label in labels]
    reported = runs(out)
    # Every reported action but the last (still going) lasts at least m decisions.
    assert all(r.stop - r.start >= m for r in reported[1:-1])
    if len(reported) > 1:
        assert reported[0].stop - reported[0].start >= 1
    # A change is reported exactly when a label has been decided m times in a row.
    for r in reported[1:]:
        assert labels[r.start - m + 1 : r.start + 1] == [r.label] * m


def test_a_stray_window_never_shows_and_a_real_change_comes_after_the_lag() -> None:
    decoder = HysteresisDecoder(3)
    raw = ["a"] * 5 + ["b"] + ["a"] * 4 + ["unknown"] * 2 + ["a"] + ["c"] * 6
    out = [decoder.push(_decision(label)).label for label in raw]
    assert out == ["a"] * 15 + ["c"] * 4  # the stray b and the short unknown never show
    with pytest.raises(ValueError, match="min_decisions must be >= 1"):
        HysteresisDecoder(0)


def test_the_majority_decoder_holds_the_most_frequent_recent_label() -> None:
    decoder = MajorityDecoder(3)
    out = [decoder.push(_decision(label)).label for label in ["a", "a", "b", "b", "b", "a"]]
    assert out == ["a", "a", "a", "b", "b", "b"]
