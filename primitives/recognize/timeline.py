"""The segments of a stream as its action events place them, with the decoder's revisions.

A :class:`Timeline` holds breakpoints: from a frame on, an action holds until the next
breakpoint. A reported change adds one at the change's onset (never before the start of the
action it replaces). A decoder that revises its newest decisions (``segments``) gives their
labels on its best path (:meth:`OnlineRecognizer.revised
<primitives.recognize.recognizer.OnlineRecognizer.revised>`); :meth:`Timeline.revise` takes them
from the first frame where they differ from the timeline: the breakpoints from that frame on
are withdrawn and the revised segments put in their place. ``primitives evaluate --stream``
scores these frames (``*_by_onset``) and the service publishes the same breakpoints as action
events (``start`` and ``revise``), so the two agree by construction.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from primitives.vocab.vocabulary import base_label

__all__ = ["Segment", "Timeline", "revised_segments"]


@dataclass(frozen=True)
class Segment:
    """From frame ``start`` on, ``label`` holds (until the next segment's start)."""

    start: int
    label: str


def revised_segments(revised: Sequence[tuple[int, str]], newest: int) -> list[Segment]:
    """The decoder's revisable decisions, (frames before ``newest``, label) oldest first, as
    segments: consecutive decisions of one label are one."""
    out: list[Segment] = []
    for ago, label in revised:
        if ago < 0 or ago > newest:
            raise ValueError(f"a decision {ago} frames before frame {newest}: outside the stream")
        if not out or out[-1].label != label:
            out.append(Segment(newest - ago, label))
    return out


class Timeline:
    """Breakpoints of the reported actions, in frames (or sequence numbers), oldest first."""

    def __init__(self) -> None:
        self._starts: list[int] = []
        self._labels: list[str] = []

    def __len__(self) -> int:
        return len(self._starts)

    @property
    def current_start(self) -> int:
        """Where the newest segment starts (0 before any)."""
        return self._starts[-1] if self._starts else 0

    @property
    def current_label(self) -> str | None:
        """The newest segment's label (``None`` before any)."""
        return self._labels[-1] if self._labels else None

    def start(self, frame: int, label: str) -> int:
        """A reported change to ``label`` with its onset at ``frame``; the frame it is placed at
        (never before the newest segment's start, which it then replaces)."""
        frame = max(frame, self.current_start)
        if self._starts and self._starts[-1] == frame:
            self._starts.pop()
            self._labels.pop()
        self._starts.append(frame)
        self._labels.append(label)
        return frame

    def restate(self, frame: int, label: str) -> None:
        """From ``frame`` on, ``label``: the breakpoints from that frame on are withdrawn (what a
        subscriber does with a ``revise`` action event)."""
        cut = bisect.bisect_left(self._starts, frame)
        del self._starts[cut:], self._labels[cut:]
        self._starts.append(frame)
        self._labels.append(label)

    def label_at(self, frame: int) -> str | None:
        """The label the timeline gives ``frame`` (``None`` before the first segment)."""
        i = bisect.bisect_right(self._starts, frame) - 1
        return self._labels[i] if i >= 0 else None

    def _first_difference(self, segments: Sequence[Segment], end: int) -> int | None:
        """The first frame from ``segments[0].start`` to ``end`` whose base label differs."""
        for k, segment in enumerate(segments):
            stop = segments[k + 1].start if k + 1 < len(segments) else end + 1
            held = self.label_at(segment.start)
            if held is None or base_label(held) != segment.label:
                return segment.start
            first = bisect.bisect_right(self._starts, segment.start)
            for i in range(first, bisect.bisect_left(self._starts, stop)):
                if base_label(self._labels[i]) != segment.label:
                    return self._starts[i]
        return None

    def revise(self, segments: Sequence[Segment], end: int) -> list[Segment]:
        """Take the revised ``segments`` (base labels) of frames ``segments[0].start`` to ``end``
        from the first frame where they differ; the segments that changed (empty: none).

        The breakpoints from that frame on are withdrawn. The first segment returned starts
        there, or where the segment held before it starts when it goes on (the same label).
        """
        if not segments:
            return []
        frame = self._first_difference(segments, end)
        if frame is None:
            return []
        cut = bisect.bisect_left(self._starts, frame)
        del self._starts[cut:], self._labels[cut:]
        label = next(s.label for s in reversed(segments) if s.start <= frame)
        later = [s for s in segments if s.start > frame]
        if self._labels and base_label(self._labels[-1]) == label:
            head = Segment(self._starts[-1], label)  # the segment held before goes on
        else:
            head = Segment(frame, label)
            self._starts.append(frame)
            self._labels.append(label)
        for s in later:
            self._starts.append(s.start)
            self._labels.append(s.label)
        return [head, *later]

    def starting(self, after: int, before: int) -> list[Segment]:
        """The segments that start after frame ``after`` and before frame ``before``, oldest first
        (with the label as held: a unit's name from :meth:`start`, a base label from a revision)."""
        first, stop = bisect.bisect_right(self._starts, after), bisect.bisect_left(self._starts, before)
        return [Segment(self._starts[i], self._labels[i]) for i in range(first, stop)]

    def forget_before(self, frame: int) -> None:
        """Drop the breakpoints no frame from ``frame`` on needs (a live stream's old ones)."""
        keep = max(bisect.bisect_right(self._starts, frame) - 1, 0)
        del self._starts[:keep], self._labels[:keep]

    def labels(self, n_frames: int) -> np.ndarray:
        """Each of frames ``0 .. n_frames - 1``'s base label (``""`` before the first segment)."""
        out = np.full(n_frames, "", dtype=object)
        bounds = [*self._starts[1:], n_frames]
        for start, stop, label in zip(self._starts, bounds, self._labels, strict=True):
            out[start:stop] = base_label(label)
        return out
