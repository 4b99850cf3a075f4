"""The watch client's --json records."""

from __future__ import annotations

from clients.watch import event_record
from service.schemas import ActionEvent, BehaviorEvent


def test_action_records_carry_the_decoders_start_and_the_frame_it_was_reported_at() -> None:
    start = ActionEvent(
        performer="p", phase="start", label="wave", unit=2, confidence=0.87654, start=1.5, seq=102, start_seq=90
    )
    record = event_record(start)
    assert record == {
        "kind": "action", "performer": "p", "label": "wave", "confidence": 0.877, "start": 1.5, "end": None,
        "unit": 2, "params": [], "seq": 102, "start_seq": 90,
    }  # fmt: skip
    end = ActionEvent(performer="p", phase="end", label="wave", unit=2, confidence=0.5, start=1.5, end=3.0, seq=190)
    assert event_record(end) == {
        "kind": "action_end", "performer": "p", "label": "wave", "confidence": 0.5, "start": 1.5, "end": 3.0,
    }  # fmt: skip
    revised = ActionEvent(
        performer="p", phase="revise", label="wave", unit=2, confidence=1.0, start=1.25, seq=200, start_seq=75
    )
    assert event_record(revised) == {
        "kind": "action_revised", "performer": "p", "label": "wave", "confidence": 1.0, "start": 1.25, "unit": 2,
        "seq": 200, "start_seq": 75,
    }  # fmt: skip
    behavior = BehaviorEvent(
        performer="p", phase="start", behavior=0, label="wave > punch", progress=0.5, actions_done=1,
        confidence=0.9, start=1.5,
    )  # fmt: skip
    assert event_record(behavior)["kind"] == "behavior"  # type: ignore[index]
    assert event_record(object()) is None
