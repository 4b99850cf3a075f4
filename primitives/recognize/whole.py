"""A whole motion through the online recognizer, as the service feeds it: :func:`recognize`.

Every caller that wants the recognizer's view of a recording (``primitives evaluate
--stream``, the demo's summary, the benchmarks) pushes its frames one by one through
:class:`~primitives.recognize.recognizer.OnlineRecognizer` and keeps, per frame, the reported
label, the same labels with each change moved back to the decoder's onset (where the
service's action events place the start), and the distance behind ``unknown``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from primitives.data.motion import Motion
from primitives.recognize.decision import Decision
from primitives.recognize.recognizer import OnlineRecognizer
from primitives.recognize.timeline import Timeline, revised_segments
from primitives.vocab.vocabulary import Vocabulary, base_label

__all__ = ["Recognition", "Run", "recognize", "recognize_each"]


@dataclass(frozen=True)
class Run:
    """One run of a label: frames ``start`` (inclusive) to ``stop`` (exclusive)."""

    label: str
    start: int
    stop: int


@dataclass(frozen=True)
class Recognition:
    """The recognizer's view of every frame of one motion.

    Attributes
    ----------
    labels : ndarray of str, shape (n_frames,)
        The action each frame was reported as when it arrived (its unit's label; ``unknown``).
    by_onset : ndarray of str, shape (n_frames,)
        The same, each reported change moved back to the decoder's onset (never before the
        start of the action it replaces), as the service's action events place it; with a
        decoder that revises (``segments``), the frames of its last decisions as revised by the
        evidence since (:meth:`OnlineRecognizer.revised`), so each frame's final label.
    distances : ndarray of shape (n_frames,)
        Distance to the nearest training point, in units of the unknown threshold.
    decisions : list of Decision
        The current decision after each frame (one object for all the frames it covers).
    seconds : ndarray of shape (n_frames,)
        Time each frame's push took.
    lag_seconds : float
        The decoder's largest lag after a clean change of motion.
    fps : float
    novelty : ndarray of shape (n_frames,), optional
        The decoder's evidence for unseen motion after each frame
        (:attr:`OnlineRecognizer.novelty`), for the evidence and segments decoders.
    """

    labels: np.ndarray
    by_onset: np.ndarray
    distances: np.ndarray
    decisions: list[Decision] = field(repr=False)
    seconds: np.ndarray = field(repr=False)
    lag_seconds: float
    fps: float
    novelty: np.ndarray | None = field(default=None, repr=False)

    def runs(self, onset: bool = True) -> list[Run]:
        """The runs of one label, by onset (``onset``) or as reported."""
        labels = self.by_onset if onset else self.labels
        if labels.size == 0:
            return []
        cuts = np.flatnonzero(labels[1:] != labels[:-1]) + 1
        starts = np.concatenate([[0], cuts])
        stops = np.concatenate([cuts, [labels.size]])
        return [Run(str(labels[a]), int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def recognize(vocabulary: Vocabulary, motion: Motion | np.ndarray) -> Recognition:
    """Every frame of ``motion`` through a new :class:`OnlineRecognizer` of ``vocabulary``.

    Parameters
    ----------
    vocabulary : Vocabulary
        With the recognizer settings (the decoder) it carries.
    motion : Motion or ndarray of shape (n_frames, n_channels)
        In the vocabulary's channels (a :class:`Motion` is reordered to them by name).

    Returns
    -------
    Recognition

    Raises
    ------
    ValueError
        The frames do not have the vocabulary's channels, or hold NaN or infinity.

    Examples
    --------
    >>> result = recognize(vocab, motion)               # doctest: +SKIP
    >>> [(s.label, s.start) for s in result.runs()]  # doctest: +SKIP
    """
    return recognize_each([vocabulary], motion)[0]


def recognize_each(vocabularies: Sequence[Vocabulary], motion: Motion | np.ndarray) -> list[Recognition]:
    """:func:`recognize` of ``motion`` by each of ``vocabularies``, one vocabulary under several
    decoder settings (:meth:`Vocabulary.decoder_only_differs`), describing each window once.

    The first recognizer that carries each unit's distance (or the first) describes the windows;
    the others decode its window decisions (:meth:`OnlineRecognizer.follow`), so every result
    equals :func:`recognize`'s but for ``seconds``, which for those is their decoding only.

    Raises
    ------
    ValueError
        No vocabulary, vocabularies that differ in more than their decoders, or frames as
        :func:`recognize` refuses them.
    """
    if not vocabularies:
        raise ValueError("vocabularies is empty: pass at least one")
    first = vocabularies[0]
    for i, other in enumerate(vocabularies[1:], 1):
        if not first.decoder_only_differs(other):
            raise ValueError(f"vocabularies[{i}] differs from vocabularies[0] in more than its decoder settings")
    values = _frames(first, motion)
    recognizers = [OnlineRecognizer(v) for v in vocabularies]
    lead = next((i for i, r in enumerate(recognizers) if r.unit_distances), 0)
    leader = recognizers[lead]
    tapes = [_Tape(len(values), r) for r in recognizers]
    # One BLAS thread, as the service runs: a frame's products are too small to share.
    with threadpool_limits(1, user_api="blas"):
        for t, frame in enumerate(values):
            began = time.perf_counter()
            tapes[lead].take(t, leader.push(frame), began)
            for tape, recognizer in zip(tapes, recognizers, strict=True):
                if recognizer is not leader:
                    began = time.perf_counter()
                    tape.take(t, recognizer.follow(leader), began)
    return [tape.result() for tape in tapes]


class _Tape:
    """What one recognizer reported of each frame, and where its events place the segments."""

    def __init__(self, n: int, recognizer: OnlineRecognizer) -> None:
        self.recognizer = recognizer
        self.labels = np.empty(n, dtype=object)
        self.distances = np.empty(n)
        self.seconds = np.empty(n)
        self.decisions: list[Decision] = []
        self.timeline, self.taken = Timeline(), 0
        self.reported: str | None = None
        self.novelty = np.full(n, np.nan) if recognizer.novelty is not None else None

    def take(self, t: int, decision: Decision, began: float) -> None:
        """Frame ``t``'s decision, the push having begun at ``began`` (``perf_counter``)."""
        recognizer = self.recognizer
        self.seconds[t] = time.perf_counter() - began
        self.decisions.append(decision)
        self.labels[t], self.distances[t] = base_label(decision.label), decision.distance
        if decision.label != self.reported:
            # Never before the start of the action it replaces (the service places it the same).
            self.timeline.start(t - recognizer.onset_frames_ago, decision.label)
            self.reported = decision.label
        if self.novelty is not None:
            self.novelty[t] = recognizer.novelty
        if recognizer.revises and recognizer.decisions != self.taken:
            # Only a decision changes the decoder's best path.
            self.taken = recognizer.decisions
            self.timeline.revise(revised_segments(recognizer.revised(), t), t)

    def result(self) -> Recognition:
        n = self.labels.size
        return Recognition(
            labels=self.labels.astype(str),
            by_onset=self.timeline.labels(n).astype(str),
            distances=self.distances,
            decisions=self.decisions,
            seconds=self.seconds,
            lag_seconds=self.recognizer.max_lag_seconds,
            fps=self.recognizer.vocab.manifest.fps,
            novelty=self.novelty,
        )


def _frames(vocabulary: Vocabulary, motion: Motion | np.ndarray) -> np.ndarray:
    if isinstance(motion, Motion):
        channels = tuple(vocabulary.channels)
        if tuple(motion.channels) != channels:
            index = {c: i for i, c in enumerate(motion.channels)}
            missing = [c for c in channels if c not in index]
            if missing:
                raise ValueError(f"motion lacks {len(missing)} of the vocabulary's channels, e.g. {missing[:3]}")
            return np.asarray(motion.values, dtype=np.float64)[:, [index[c] for c in channels]]
        return np.asarray(motion.values, dtype=np.float64)
    values = np.asarray(motion, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != len(vocabulary.channels):
        raise ValueError(
            f"motion must be (n_frames, {len(vocabulary.channels)}) for the vocabulary's channels, "
            f"got shape {values.shape}"
        )
    return values
