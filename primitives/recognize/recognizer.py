"""Recognizing actions in new motion: segments at once, or frames one at a time.

Assignment follows the paper's section 7: a new window or segment is described like the
training segments, its neighbourhood among the training points is found as in spatio-temporal
Isomap, and those distances pick the closest action unit (a distance-weighted vote of the
``recognize_neighbors`` nearest training points). Motion farther from every training point than
the vocabulary's ``unknown_distance`` is reported as :data:`~primitives.vocab.vocabulary.UNKNOWN`
(or as its novelty rule says; a vocabulary with a ``novelty_source`` asks that second reference,
of other features, instead: :func:`source_novel`). Each
decision also carries the point's out-of-sample projection into every substructure's embedding:
the action's coordinates, which parameterize its primitive. It is computed when first read (an
action event's parameters, an imitation command), for all the points of one call at once: most
live decisions only confirm the action in progress and never need it.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from primitives.errors import SettingsError
from primitives.isomap.neighbors import pairwise_sq_distances
from primitives.recognize.decision import Decision
from primitives.recognize.decoding import (
    Decoder,
    DurationDecoder,
    EvidenceDecoder,
    HysteresisDecoder,
    MajorityDecoder,
    decisions_to_change,
)
from primitives.recognize.kernels import nearest, nearest_with_units, relative_score
from primitives.recognize.novelty import label_distances, relative_novelty
from primitives.recognize.streaming import WindowEncoder, points_together
from primitives.represent.descriptors import segment_descriptor
from primitives.vocab.runtime import Reference
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary

__all__ = [
    "TOGETHER_FROM",
    "Decision",
    "OnlineRecognizer",
    "SourceNovelty",
    "assign",
    "classify_segment",
    "extend_together",
    "source_novel",
]

#: Decisions of one vocabulary due at once from which :func:`extend_together` makes them in one
#: stack of products: below it, one by one through the compiled kernels is faster (per
#: decision, back to back, on this project's 2-core machine: 163 against 396 us alone, 112
#: against 154 us for four, 97 against 94 us for eight, 98 against 88 us for sixteen).
TOGETHER_FROM = 8


def assign(
    vocab: Vocabulary,
    reduced: list[np.ndarray],
    stream: bool = False,
    per_unit: bool = False,
    novel: SourceNovelty | None = None,
) -> list[Decision]:
    """Decide for points given as reduced descriptors, one (m, p_s) array per substructure.

    ``stream``: compare with the vocabulary's stream reference windows (when it has them)
    instead of its training segments; a sliding window is then compared with windows cut
    the same way, not with segments aligned to action boundaries. ``per_unit``: every
    decision also carries the distance to each unit (:attr:`Decision.unit_distances`).
    ``novel``: which points are ``unknown`` and at what distance, decided by the vocabulary's
    novelty source (:func:`source_novel`) instead of by its own rule.
    """
    body = np.hstack(reduced)
    reference = vocab.runtime.reference(stream)
    d2 = pairwise_sq_distances(body, reference.points, reference.sq)
    k = min(vocab.recognizer.recognize_neighbors, d2.shape[1])
    if k == 1:
        nn = d2.argmin(axis=1)[:, None]
    else:
        nn = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < d2.shape[1] else np.argsort(d2, axis=1)
    nn_d = np.sqrt(np.take_along_axis(d2, nn, axis=1))
    threshold = reference.unknown_distance
    # Each unit's distance for the relative novelty, unless the novelty source decides instead.
    wanted = per_unit or (reference.relative_unknown is not None and novel is None)
    by_unit = np.sqrt(reference.nearest_by_unit(d2, vocab.n_units)) / threshold if wanted else None
    return _decisions(vocab, reduced, reference, nn, nn_d, by_unit, novel)


def _decisions(
    vocab: Vocabulary,
    reduced: list[np.ndarray],
    reference: Reference,
    nn: np.ndarray,
    nn_d: np.ndarray,
    by_unit: np.ndarray | None,
    given: SourceNovelty | None = None,
) -> list[Decision]:
    """The decisions of points whose nearest reference points are ``nn`` (m, k) at distances ``nn_d``
    (``given``: which are ``unknown``, and their distances, by the novelty source instead)."""
    threshold = reference.unknown_distance
    voters = reference.units[nn]
    m = nn.shape[0]
    rows = np.arange(m)
    if nn.shape[1] == 1:
        winners = voters[:, 0]
        confidence = np.ones(m)
    else:
        # Distance-weighted votes of the nearest reference points, per unit.
        votes = np.zeros((m, vocab.n_units))
        np.add.at(votes, (rows[:, None], voters), 1.0 / (nn_d + 1e-9 * threshold))
        winners = votes.argmax(axis=1)
        confidence = votes[rows, winners] / votes.sum(axis=1)
    nearest = nn_d.min(axis=1) / threshold if given is None else given.distance
    novel = given.novel if given is not None else _novel(reference, by_unit)
    ratio = given.ratio if given is not None else _novelty_ratio(reference, by_unit)
    projection = _Projection(vocab, reduced)
    names = vocab.unit_names
    return [
        _decision(
            names,
            int(winners[row]),
            float(confidence[row]),
            float(nearest[row]),
            partial(projection.row, row),
            by_unit[row] if by_unit is not None else None,
            bool(novel[row]) if novel is not None else None,
            float(ratio[row]) if ratio is not None else None,
        )
        for row in range(m)
    ]


def _novel(reference: Reference, by_unit: np.ndarray | None) -> np.ndarray | None:
    """With the relative novelty (``novelty: relative``), whether each row of ``by_unit`` is
    unknown by it; ``None`` for the distance rule."""
    if reference.relative_unknown is None:
        return None
    if by_unit is None or reference.label_of is None:
        raise ValueError("the relative novelty needs the distances to every unit and the units' labels")
    return relative_novelty(label_distances(by_unit, reference.label_of)) > reference.relative_unknown


def _novelty_ratio(reference: Reference, by_unit: np.ndarray | None) -> np.ndarray | None:
    """With the relative novelty, each row's score over its threshold (above 1: unknown);
    ``None`` for the distance rule."""
    if reference.relative_unknown is None or by_unit is None or reference.label_of is None:
        return None
    return relative_novelty(label_distances(by_unit, reference.label_of)) / reference.relative_unknown


@dataclass(frozen=True)
class SourceNovelty:
    """What a novelty source (``Vocabulary.novelty_source``) says of some points.

    Attributes
    ----------
    novel : ndarray of shape (m,) of bool
        Which are ``unknown`` by the source's rule.
    distance : ndarray of shape (m,)
        Each one's distance to the source's nearest reference point, in units of its threshold
        (what the decisions then report as :attr:`Decision.distance`).
    ratio : ndarray of shape (m,)
        Each one's novelty by the source's rule over its threshold (above 1: unknown; the
        distance under the distance rule): :attr:`Decision.novelty_ratio`.
    """

    novel: np.ndarray
    distance: np.ndarray
    ratio: np.ndarray


def source_novel(vocab: Vocabulary, values: np.ndarray, ends: np.ndarray | None = None) -> SourceNovelty | None:
    """What the vocabulary's novelty source says of the windows (or, with ``ends`` None, the
    whole segment) of frames ``values``; ``None`` without a novelty source.

    ``ends``: the last frame of each window of ``vocab.manifest.window_frames`` frames.
    """
    source = vocab.novelty_source
    if source is None:
        return None
    if ends is None:
        decisions = [classify_segment(source, values)]
    else:
        points = source.window_points(source.frame_features(values), ends, vocab.manifest.window_frames)
        decisions = assign(source, points, stream=True)
    return SourceNovelty(
        np.array([d.label == UNKNOWN for d in decisions]),
        np.array([d.distance for d in decisions], dtype=np.float64),
        np.array([d.rule_novelty for d in decisions], dtype=np.float64),
    )


def _window_novel(vocab: Vocabulary, point: np.ndarray) -> tuple[bool, float, float]:
    """Whether ``vocab``'s own rule calls one window's point (its encoder's) ``unknown``, its
    nearest distance in units of the threshold, and its novelty over the rule's threshold,
    through the compiled kernels."""
    reference = vocab.runtime.reference(stream=True)
    if reference.relative_unknown is not None and reference.label_of is not None:
        _, d2, by_unit = nearest_with_units(point, reference.columns, reference.sq, reference.units, vocab.n_units, 1)
        score = relative_score(np.sqrt(by_unit) / reference.unknown_distance, reference.label_of)
        distance = math.sqrt(d2[0]) / reference.unknown_distance
        return bool(score > reference.relative_unknown), distance, score / reference.relative_unknown
    _, d2 = nearest(point, reference.columns, reference.sq, 1)
    distance = math.sqrt(d2[0]) / reference.unknown_distance
    return distance > 1.0, distance, distance


def _decision(
    names: list[str],
    unit: int,
    confidence: float,
    nearest: float,
    source: Callable[[], np.ndarray],
    distances: np.ndarray | None = None,
    novel: bool | None = None,
    ratio: float | None = None,
) -> Decision:
    """The winning ``unit``'s decision, or ``unknown`` when the nearest reference point lies beyond
    the threshold (``nearest``, in units of it, above 1), or with the relative novelty when
    ``novel`` says so; ``ratio``: :attr:`Decision.novelty_ratio`."""
    if (nearest > 1.0) if novel is None else novel:
        return Decision(UNKNOWN, -1, 0.0, nearest, source, distances, ratio)
    return Decision(names[unit], unit, confidence, nearest, source, distances, ratio)


class _Projection:
    """The out-of-sample projection of ``reduced``'s points, computed for all of them when one is first read."""

    def __init__(self, vocab: Vocabulary, reduced: list[np.ndarray]) -> None:
        self._vocab: Vocabulary | None = vocab
        self._reduced: list[np.ndarray] | None = reduced
        self._embeddings: np.ndarray | None = None

    def row(self, row: int) -> np.ndarray:
        if self._embeddings is None:
            assert self._vocab is not None and self._reduced is not None
            self._embeddings = self._vocab.runtime.project(self._reduced)
            self._vocab = self._reduced = None
        return self._embeddings[row]


def classify_segment(vocab: Vocabulary, values: np.ndarray) -> Decision:
    """The action of a whole segment of joint-angle frames (n_frames, n_channels).

    A vocabulary of whole segments describes the segment at once; a vocabulary of windows
    decides every window over the segment and takes the majority (confidence: its share).
    """
    values = _check_frames(vocab, values)
    feats = vocab.frame_features(values)
    if vocab.manifest.segmentation != "windows":
        spec = vocab.descriptor
        reduced = [
            s.reduce(segment_descriptor(f, spec)[None, :]) for s, f in zip(vocab.substructures, feats, strict=True)
        ]
        return assign(vocab, reduced, novel=source_novel(vocab, values))[0]
    length, hop = vocab.manifest.window_frames, vocab.manifest.hop_frames
    n = values.shape[0]
    ends = np.arange(min(length, n) - 1, n, hop)
    decisions = assign(vocab, vocab.window_points(feats, ends, length), novel=source_novel(vocab, values, ends))
    counts = Counter(d.label for d in decisions)
    label, count = counts.most_common(1)[0]
    chosen = [d for d in decisions if d.label == label]
    ratios = [d.novelty_ratio for d in decisions if d.novelty_ratio is not None]
    return Decision(
        label,
        chosen[0].unit,
        count / len(decisions),
        float(np.median([d.distance for d in decisions])),
        np.mean([d.embedding for d in chosen], axis=0),
        novelty_ratio=float(np.median(ratios)) if ratios else None,
    )


def _check_frames(vocab: Vocabulary, values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != len(vocab.channels):
        raise ValueError(f"frames have shape {values.shape}, the vocabulary expects (n_frames, {len(vocab.channels)})")
    if not np.all(np.isfinite(values)):
        raise ValueError("frames contain NaN or infinity")
    return values


class OnlineRecognizer:
    """Frame-by-frame recognition with a causal sliding window.

    Every ``every`` frames the window of the vocabulary's ``window_frames`` frames ending at the
    newest frame is described, projected and assigned; the vocabulary's decoder
    (:mod:`primitives.recognize.decoding`, ``RecognizerSettings.decoder``) turns those decisions
    into the reported one: by default the majority of the decisions of the last
    ``smooth_seconds`` (a causal filter against flicker).

    Parameters
    ----------
    vocab : Vocabulary
    every : int, optional
        Frames between decisions; default the vocabulary's hop, at most 12.
    smooth_seconds : float, default=0.3

    Examples
    --------
    >>> rec = OnlineRecognizer(vocab)               # doctest: +SKIP
    >>> for frame in motion.values:                 # doctest: +SKIP
    ...     decision = rec.push(frame)
    """

    def __init__(self, vocab: Vocabulary, every: int | None = None, smooth_seconds: float = 0.3) -> None:
        self.vocab = vocab
        self.length = vocab.manifest.window_frames
        self.every = every if every is not None else max(1, min(vocab.manifest.hop_frames, 12))
        if self.every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        settings = vocab.recognizer
        self.decoder: Decoder
        if settings.decoder == "auto":
            raise SettingsError(
                "decoder 'auto' is chosen when training (primitives train --decoder auto); "
                "to serve a vocabulary, name a decoder: majority, hysteresis, duration, evidence or segments"
            )
        if settings.decoder == "hysteresis":
            self.decoder = HysteresisDecoder(settings.min_decisions)
        elif settings.decoder == "evidence":
            self.decoder = EvidenceDecoder(vocab.unit_names, settings.switch_cost, settings.max_decisions)
        elif settings.decoder == "segments":
            # No forced change: a decision is final once older than the lag.
            lag = max(1, round(settings.revision_seconds * vocab.manifest.fps / self.every))
            self.decoder = EvidenceDecoder(vocab.unit_names, settings.switch_cost, None, lag)
        elif settings.decoder == "duration":
            durations = [u.median_frames for u in vocab.manifest.units]
            counts = decisions_to_change(
                durations, settings.duration_share, self.every, settings.min_decisions, settings.max_decisions
            )
            self.decoder = DurationDecoder(counts, min(settings.min_decisions, settings.max_decisions))
        else:
            self.decoder = MajorityDecoder(max(1, round(smooth_seconds * vocab.manifest.fps / self.every)))
        relative = vocab.runtime.reference(stream=True).relative_unknown is not None
        # Each unit's distance: for the evidence decoders, and for the vocabulary's own relative
        # novelty (not where a novelty source decides unknown instead).
        self._per_unit = isinstance(self.decoder, EvidenceDecoder) or (relative and vocab.novelty_source is None)
        self._window = WindowEncoder(vocab, self.length)
        # The novelty source's own window over the same frames, when it decides unknown.
        source = vocab.novelty_source
        self._novelty_window = WindowEncoder(source, self.length) if source is not None else None
        self._channels = len(vocab.channels)
        self._count = 0
        self._current: Decision | None = None
        # Frame counts of the recent decisions, to place the decoder's onsets in frames.
        revisable = self.decoder.lag + 1 if isinstance(self.decoder, EvidenceDecoder) else 0
        self._decided: deque[int] = deque(maxlen=max(64, 2 * self.decoder.max_lag_decisions + 2, revisable))
        self._onset_frame = 0
        self._decisions = 0
        self._newest: Decision | None = None

    def reset(self) -> None:
        """Forget the stream so far."""
        self._window.reset()
        if self._novelty_window is not None:
            self._novelty_window.reset()
        self.decoder.reset()
        self._decisions = 0
        self._count = 0
        self._current = None
        self._decided.clear()
        self._onset_frame = 0
        self._newest = None

    @property
    def max_lag_seconds(self) -> float:
        """How long after a clean change of motion the decoder reports it, at most (decisions' spacing)."""
        return self.decoder.max_lag_decisions * self.every / self.vocab.manifest.fps

    @property
    def onset_frames_ago(self) -> int:
        """Frames before the newest at which the reported action began, by the decoder.

        The decision that started the evidence for it (:attr:`Decoder.onset`) was made with the
        window ending at that frame. Right after a change this is at most the decoder's lag.
        """
        return self._count - self._onset_frame

    @property
    def novelty(self) -> float | None:
        """The decoder's evidence for unseen motion now (:attr:`EvidenceDecoder.novelty`), for
        the evidence and segments decoders; ``None`` for the others."""
        return self.decoder.novelty if isinstance(self.decoder, EvidenceDecoder) else None

    @property
    def unit_distances(self) -> bool:
        """Whether its window decisions carry each unit's distance (for its decoder or its
        relative novelty)."""
        return self._per_unit

    @property
    def revises(self) -> bool:
        """Whether the decoder may revise its newest decisions (the ``segments`` decoder)."""
        return isinstance(self.decoder, EvidenceDecoder) and self.decoder.lag > 0

    def revised(self) -> list[tuple[int, str]]:
        """The newest decisions the decoder may still revise, as (frames before the newest at which
        its window ended, label on the decoder's best path), oldest first.

        Empty for a decoder that revises nothing (all but ``segments``). A frame from one of
        these decisions to the next is the decision's; the newest's label is the reported one.
        """
        if not self.revises:
            return []
        assert isinstance(self.decoder, EvidenceDecoder)
        labels = self.decoder.tail()
        decided = list(self._decided)[-len(labels) :] if labels else []
        return [(self._count - frame, label) for frame, label in zip(decided, labels, strict=True)]

    @property
    def decisions(self) -> int:
        """Window decisions made since the last reset."""
        return self._decisions

    @property
    def frames_seen(self) -> int:
        """Frames pushed since the last reset."""
        return self._count

    @property
    def frames_to_decision(self) -> int:
        """Frames until the next decision: the push of that many more frames makes it (1 before
        the first frame)."""
        if self._current is None:
            return 1
        return self.every - self._count % self.every

    @property
    def current(self) -> Decision | None:
        """The current decision, ``None`` before the first frame."""
        return self._current

    def push(self, frame: np.ndarray) -> Decision:
        """Add one frame (n_channels,) of joint angles; return the current decision."""
        frame = np.array(frame, dtype=np.float64)  # a copy: it waits until its window is read
        if frame.shape != (self._channels,):
            raise ValueError(f"frame has shape {frame.shape}, expected ({self._channels},)")
        if not np.isfinite(frame).all():
            raise ValueError("frame contains NaN or infinity")
        return self._extend(frame[None, :])

    def extend(self, frames: np.ndarray, checked: bool = False) -> Decision:
        """Add frames (n_frames, n_channels), oldest first; return the decision after the last.

        Equal to pushing them one by one. A block of at most :attr:`frames_to_decision`
        frames is stored only (its features are evaluated when a window is read) and decided
        on at its end when it reaches the next decision; a longer block is decided on at every
        decision it passes, and only the last decision is returned.

        ``checked``: the caller hands over a float64 array whose values it has checked
        (finite) and will not modify, such as the service's validated and filtered frames;
        it is kept without the copy and the scan for NaN (its shape is still checked).
        """
        return self._extend(self._owned(frames) if checked else self._checked(frames))

    def follow(self, leader: OnlineRecognizer) -> Decision:
        """Take the frame just pushed to ``leader``, a recognizer of this vocabulary under other
        decoder settings (:meth:`Vocabulary.decoder_only_differs
        <primitives.vocab.vocabulary.Vocabulary.decoder_only_differs>`), by decoding the window
        decision it made there, if any, with this recognizer's own decoder; return the decision.

        Equal to pushing the frame, without describing the window a second time. The leader must
        carry each unit's distance (:attr:`unit_distances`) when this decoder weighs them, and
        this recognizer must have followed it since both were new or reset.
        """
        if leader.every != self.every or leader.frames_seen != self._count + 1:
            raise ValueError(
                f"leader has seen {leader.frames_seen} frames every {leader.every}, "
                f"the follower {self._count} every {self.every}: follow it from the first frame"
            )
        if self._per_unit and not leader._per_unit:
            raise ValueError("leader's decisions lack each unit's distance, which this decoder weighs")
        self._count += 1
        if leader.decisions > self._decisions:
            assert leader._newest is not None
            self._settle(leader._newest)
        assert self._current is not None  # the first frame decides
        return self._current

    def _owned(self, frames: np.ndarray) -> np.ndarray:
        """``frames`` as handed over by a caller that checked them (``extend(checked=True)``)."""
        if not isinstance(frames, np.ndarray) or frames.dtype != np.float64:
            raise ValueError("checked frames must be a float64 array")
        if frames.ndim != 2 or frames.shape[1] != self._channels or frames.shape[0] == 0:
            raise ValueError(f"frames have shape {frames.shape}, expected (n_frames >= 1, {self._channels})")
        return frames

    def _checked(self, frames: np.ndarray) -> np.ndarray:
        frames = np.array(frames, dtype=np.float64)  # a copy: it waits until its window is read
        if frames.ndim != 2 or frames.shape[1] != self._channels:
            raise ValueError(f"frames have shape {frames.shape}, expected (n_frames, {self._channels})")
        if frames.shape[0] == 0:
            raise ValueError("frames has no frame: pass at least one")
        if not np.isfinite(frames).all():
            raise ValueError("frames contain NaN or infinity")
        return frames

    def _extend(self, frames: np.ndarray) -> Decision:
        while frames.shape[0]:
            due = self.frames_to_decision
            block, frames = frames[:due], frames[due:]
            self._window.extend(block)
            if self._novelty_window is not None:
                self._novelty_window.extend(block)
            self._count += block.shape[0]
            if block.shape[0] == due:
                self._decide()
        assert self._current is not None  # the first frame decides
        return self._current

    def _decide(self) -> None:
        # One window: its descriptor and nearest reference points in two compiled calls (with
        # each unit's nearest too, in the same pass, for the decoders that weigh them).
        vocab = self.vocab
        point = self._window.point()
        reference = vocab.runtime.reference(stream=True)
        k = vocab.recognizer.recognize_neighbors
        by_unit: np.ndarray | None = None
        if self._per_unit:
            index, d2, by_unit = nearest_with_units(
                point, reference.columns, reference.sq, reference.units, vocab.n_units, k
            )
            by_unit = np.sqrt(by_unit) / reference.unknown_distance
        else:
            index, d2 = nearest(point, reference.columns, reference.sq, k)
        reduced = self._window.split(point)
        given = None
        if self._novelty_window is not None:
            assert vocab.novelty_source is not None
            given = _window_novel(vocab.novelty_source, self._novelty_window.point())
        if index.size > 1:
            by_row = by_unit[None, :] if by_unit is not None else None
            novel = SourceNovelty(*(np.array([v]) for v in given)) if given is not None else None
            decided = _decisions(vocab, reduced, reference, index[None, :], np.sqrt(d2)[None, :], by_row, novel)
            self._settle(decided[0])
            return
        # The nearest point's unit, in scalars (what ``_decisions`` gives for one point and k = 1).
        source = partial(_Projection(vocab, reduced).row, 0)
        unit = int(reference.units[index[0]])
        nearest_distance = math.sqrt(d2[0]) / reference.unknown_distance
        flag, ratio = None, None
        if given is not None:
            flag, nearest_distance, ratio = given
        elif reference.relative_unknown is not None and by_unit is not None and reference.label_of is not None:
            # One window: the relative novelty in one compiled call (``_novel`` for many).
            score = relative_score(by_unit, reference.label_of)
            flag, ratio = score > reference.relative_unknown, score / reference.relative_unknown
        self._settle(_decision(vocab.unit_names, unit, 1.0, nearest_distance, source, by_unit, flag, ratio))

    def _settle(self, newest: Decision) -> None:
        """The decoder takes the newest window's decision."""
        self._newest = newest
        self._current = self.decoder.push(newest)
        self._decided.append(self._count)
        self._decisions += 1
        back = self.decoder.onset
        if back < len(self._decided):
            self._onset_frame = self._decided[-1 - back]


def extend_together(
    recognizers: Sequence[OnlineRecognizer], blocks: Sequence[np.ndarray], checked: bool = False
) -> list[Decision]:
    """``recognizers[i].extend(blocks[i], checked)`` for every ``i``, the decisions due made together.

    Where a block ends at its recognizer's next decision (it holds
    :attr:`OnlineRecognizer.frames_to_decision` frames), the recognizers of one vocabulary
    describe their windows with one stack of products
    (:func:`~primitives.recognize.streaming.points_together`) and are assigned in one
    distance computation, when they are at least :data:`TOGETHER_FROM`; any other block is
    taken on its own (fewer decisions are faster one by one, through the compiled kernels).
    Each recognizer must appear once. The decisions equal those of one
    :meth:`~OnlineRecognizer.extend` each, to rounding.

    Returns
    -------
    list of Decision
        The decision after each block, in the order of ``recognizers``.
    """
    if len(recognizers) != len(blocks):
        raise ValueError(f"{len(recognizers)} recognizers for {len(blocks)} blocks")
    if len({id(r) for r in recognizers}) != len(recognizers):
        raise ValueError("a recognizer appears more than once")
    taken = [r._owned(b) if checked else r._checked(b) for r, b in zip(recognizers, blocks, strict=True)]
    together: dict[tuple[int, int], list[int]] = {}
    out: list[Decision | None] = [None] * len(recognizers)
    for i, (r, b) in enumerate(zip(recognizers, taken, strict=True)):
        # A vocabulary whose novelty source decides unknown is decided one window at a time.
        if b.shape[0] == r.frames_to_decision and r.vocab.novelty_source is None:
            together.setdefault((id(r.vocab), r.length), []).append(i)
        else:
            out[i] = r._extend(b)
    for key, members in list(together.items()):
        if len(members) < TOGETHER_FROM:
            # Few: each decided on its own, by the compiled kernels.
            for i in members:
                out[i] = recognizers[i]._extend(taken[i])
            del together[key]
    for members in together.values():
        group = [recognizers[i] for i in members]
        for i, r in zip(members, group, strict=True):
            r._window.extend(taken[i], evaluate=False)
            r._count += taken[i].shape[0]
        first = group[0]
        reduced = points_together([r._window for r in group])
        for i, r, newest in zip(members, group, assign(first.vocab, reduced, True, first._per_unit), strict=True):
            r._settle(newest)
            out[i] = r._current
    assert all(d is not None for d in out)
    return out  # type: ignore[return-value]
