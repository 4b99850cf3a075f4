"""Keeping a live decision's path warm while the worker waits for it.

At 120 Hz one performer's decision frame comes every 0.1 s, and the service's work on it runs
after a pause in which other work on the host refilled the caches: the same decision takes 4-7
times as long as back to back (``bench/cold_cache.py``). So when the worker would otherwise
wait, it makes one decision on a throwaway performer shortly before a live performer's next
decision frame is due (:class:`DecisionClock` says when), through the same code and the same
vocabulary arrays: the frame's intake, the filter, the features, the descriptor, the nearest
points, an action event with its projection and its encoding. Nothing of it is published,
and no live performer's state is touched.

It is worth only to an idle worker: a busy one has its caches warm, and
the worker asks :meth:`DecisionClock.take` only when it has nothing waiting, and the clock
says no when the worker worked within the last 4 ms (at 120 Hz one performer leaves it idle
about 6 ms before a rehearsal; a worker busy for more than about a quarter of each frame period
is left alone).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from primitives.segment.resampling import resample
from primitives.vocab.vocabulary import Vocabulary
from service.codec import encode, parse
from service.ingest import Ingest
from service.pipeline import PerformerPipeline
from service.schemas import Frame
from service.settings import PipelineSettings

__all__ = ["DecisionClock", "Rehearsal", "instance_rows"]

#: Weight of the newest interval in a performer's mean interval between frames.
_INTERVAL_WEIGHT = 0.1
#: Longest the worker blocks before it looks at the clock again, seconds.
_LONGEST_WAIT = 0.2


def instance_rows(vocab: Vocabulary, settings: PipelineSettings, decisions: int) -> np.ndarray:
    """Motion the vocabulary knows, for a throwaway performer: a primitive's first training
    instance (zeros without primitives), shape (n_frames, n_channels), resampled long enough
    for a full window and the Kalman filter's steady step with ``decisions`` decisions after
    both, so that every kernel a live performer's frames take runs on it."""
    probe = PerformerPipeline(vocab, "probe", settings)
    frames = max(vocab.manifest.window_frames, probe.kalman.frames_to_steady) + decisions * probe.recognizer.every + 1
    primitive = next(iter(vocab.primitives.values()), None)
    if primitive is None:
        return np.zeros((frames, len(vocab.channels)))
    return resample(primitive.instances[0], frames)


class DecisionClock:
    """When each live performer's next decision frame should arrive, and when to rehearse for it.

    From each performer's last arrival, its mean interval between frames (an exponential
    average of the observed ones) and the frames its pipeline takes before its next decision.
    A rehearsal is due ``lead`` seconds before the earliest expected decision frame, once per
    expected frame, and only when the worker has been idle for ``min_idle`` seconds (a worker
    that worked just before has its caches warm) and the frame is not due within ``margin``
    seconds (the rehearsal would delay it).

    Parameters
    ----------
    lead : float
        Seconds before an expected decision frame that a rehearsal is made (> 0).
    min_idle : float, optional
        Seconds the worker must have been idle.
    margin : float, optional
        A rehearsal is skipped when the frame is due within this many seconds.
    """

    def __init__(self, lead: float, min_idle: float = 0.004, margin: float = 0.0005) -> None:
        if not lead > 0:
            raise ValueError(f"lead must be > 0 seconds, got {lead}")
        if not (min_idle >= 0 and 0 <= margin < lead):
            raise ValueError(f"min_idle must be >= 0 and margin in [0, lead), got {min_idle} and {margin}")
        self.lead, self.min_idle, self.margin = float(lead), float(min_idle), float(margin)
        # performer -> (last arrival, mean interval, frames to the next decision)
        self._state: dict[str, tuple[float, float, int]] = {}
        self._taken = -math.inf  # the expected frame the last rehearsal (made or skipped) was for
        self._worked = -math.inf

    def saw(self, performer: str, received: float, frames_left: int) -> None:
        """A frame of ``performer`` arrived at ``received`` (``perf_counter``) and was taken;
        its pipeline decides again after ``frames_left`` more frames."""
        before = self._state.get(performer)
        if before is None:
            interval = math.nan
        else:
            step = received - before[0]
            interval = step if math.isnan(before[1]) else before[1] + _INTERVAL_WEIGHT * (step - before[1])
        self._state[performer] = (received, interval, frames_left)

    def forget(self, performer: str) -> None:
        """``performer`` was evicted."""
        self._state.pop(performer, None)

    def worked(self, now: float) -> None:
        """The worker finished a piece of work at ``now``."""
        self._worked = now

    def next_due(self, after: float = -math.inf) -> float | None:
        """The earliest expected arrival of a decision frame later than ``after`` (``perf_counter``),
        None when none is known."""
        due = [
            at
            for last, interval, left in self._state.values()
            if not math.isnan(interval) and (at := last + interval * left) > after
        ]
        return min(due) if due else None

    def wait(self, now: float) -> float:
        """Seconds the worker may block for frames before the next rehearsal is due (at most 0.2)."""
        # Frames already rehearsed for (or skipped) are passed over: a performer that stopped
        # sending keeps its last expectation until it is evicted, and must not hold back others.
        due = self.next_due(self._taken)
        if due is None:
            return _LONGEST_WAIT
        return min(_LONGEST_WAIT, max(0.0, due - self.lead - now))

    def take(self, now: float) -> bool:
        """Whether to rehearse now (the worker has nothing waiting). A rehearsal due now is
        taken, made or skipped, so that the worker blocks again until new frames come."""
        due = self.next_due(self._taken)
        if due is None or due - now > self.lead:
            return False
        self._taken = due
        return due - now >= self.margin and now - self._worked >= self.min_idle


class Rehearsal:
    """One decision on a throwaway performer, as a live one's would be made, and nothing published.

    Parameters
    ----------
    vocab : Vocabulary
    settings : PipelineSettings
    layout : str
        The channel layout id of the frames (the vocabulary's own).
    """

    def __init__(self, vocab: Vocabulary, settings: PipelineSettings, layout: str) -> None:
        self.vocab = vocab
        self._settings = settings.model_copy(update={"commands": False})
        self._layout = layout
        self._rows = instance_rows(vocab, self._settings, 4)
        self._ingest = Ingest(vocab, self._settings)
        self._seq = 0
        #: Rehearsals run to their end, and times the instance was started again.
        self.count = 0
        self.restarts = 0

    def run(self, interrupted: Callable[[], bool] = lambda: False) -> bool:
        """Make one decision and build one action event from it; stop early when ``interrupted()``.

        Returns whether it ran to its end.
        """
        fps = self.vocab.manifest.fps
        pipeline = self._ingest.pipelines.get("rehearsal")
        if pipeline is not None and self._seq >= len(self._rows):
            # Start the instance again, as a fresh performer would (the filter back on its schedule).
            self._ingest = Ingest(self.vocab, self._settings)
            self._seq = 0
            self.restarts += 1
            pipeline = None
        # The frames before the decision frame are only held: pushed without their intake.
        while pipeline is not None and pipeline.frames_to_decision > 1:
            pipeline.push(self._seq, self._seq / fps, self._rows[self._seq % len(self._rows)])
            self._seq += 1
        if interrupted():
            return False
        # The decision frame through the whole intake, as a live frame comes.
        row = self._rows[self._seq % len(self._rows)]
        frame = Frame(performer="rehearsal", seq=self._seq, t=self._seq / fps, values=row.tolist(), layout=self._layout)
        got = self._ingest.push("rehearsal", encode(frame), defer=True)
        self._seq += 1
        self._ingest.settle([got])
        if got.pipeline is None or interrupted():
            return False
        decision = got.pipeline.recognizer.current
        if decision is not None:
            # The event a change would give, with its parameters (the projection), encoded.
            event = got.pipeline.start_event(decision, self._seq / fps, self._seq)
            parse(encode(event))
        self.count += 1
        return True
