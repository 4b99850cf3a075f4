"""The segments as action events place them: ``primitives.recognize.timeline``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from primitives.recognize.timeline import Segment, Timeline, revised_segments


def test_a_change_never_starts_before_the_action_it_replaces() -> None:
    timeline = Timeline()
    assert timeline.start(10, "a") == 10 and timeline.current_label == "a"
    assert timeline.start(4, "b") == 10  # clipped: replaces a, which had no frame
    assert len(timeline) == 1 and timeline.label_at(12) == "b" and timeline.label_at(3) is None
    assert timeline.start(20, "c#2") == 20
    assert list(timeline.labels(24)) == [""] * 10 + ["b"] * 10 + ["c"] * 4


def test_a_revision_withdraws_from_the_first_frame_it_differs() -> None:
    timeline = Timeline()
    for frame, label in [(0, "a"), (30, "b"), (36, "a"), (50, "c")]:
        timeline.start(frame, label)
    # The decoder's best path from frame 24 on: a until 50, then c. The flicker b goes; a goes on.
    changed = timeline.revise([Segment(24, "a"), Segment(50, "c")], 60)
    assert changed == [Segment(0, "a"), Segment(50, "c")]
    assert list(timeline.labels(60)) == ["a"] * 50 + ["c"] * 10
    assert timeline.revise([Segment(40, "a"), Segment(50, "c")], 60) == []  # nothing differs
    # A change placed later than the events placed it.
    assert timeline.revise([Segment(40, "a"), Segment(55, "c")], 60) == [Segment(0, "a"), Segment(55, "c")]
    assert timeline.current_start == 55
    timeline.forget_before(56)
    assert len(timeline) == 1 and timeline.label_at(58) == "c"


def test_revisable_decisions_become_segments() -> None:
    assert revised_segments([(20, "a"), (10, "a"), (0, "b")], 100) == [Segment(80, "a"), Segment(100, "b")]
    with pytest.raises(ValueError, match="outside the stream"):
        revised_segments([(5, "a")], 3)


@given(
    st.lists(
        st.tuples(st.booleans(), st.integers(0, 12), st.lists(st.sampled_from("abu"), min_size=1, max_size=4)),
        min_size=1,
        max_size=30,
    )
)
def test_a_subscriber_restating_the_revisions_has_the_same_frames(ops: list[tuple[bool, int, list[str]]]) -> None:
    ours, theirs = Timeline(), Timeline()
    frame = 0
    for is_start, step, labels in ops:
        frame += step
        if is_start or not len(ours):
            placed = ours.start(frame - step // 2, labels[0])
            theirs.start(placed, labels[0])
            continue
        first = max(frame - 3 * len(labels), 0)
        decisions = [(frame - (first + 3 * i), label) for i, label in enumerate(labels) if first + 3 * i <= frame]
        for segment in ours.revise(revised_segments(decisions, frame), frame):
            theirs.restate(segment.start, segment.label)
        n = frame + 1
        np.testing.assert_array_equal(ours.labels(n), theirs.labels(n))
        # The revised frames hold the decoder's labels.
        for ago, label in decisions:
            assert ours.label_at(frame - ago) == label
