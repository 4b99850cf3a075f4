"""Choosing the stream decoder and its setting over the training groups (``--decoder auto``).

The candidates (:data:`CANDIDATES`) are the decoders of :mod:`primitives.recognize.decoding`
with the settings ``bench/decoders.py`` compares: the majority filter (first: it wins a full
tie), hysteresis with M = 2, 3, 5, 8, 12 decisions, the duration decoder at 0.1, 0.25 and 0.5
of a unit's median training run, the evidence decoder with a change costing 1, 2 or 4, and the
segments decoder (the evidence decoder revising its last 0.7 s) at the same three costs.
The criterion: the mean of ``accuracy_known`` and ``edit_score`` of the held-out group
streamed frame by frame (frame accuracy and the order of the recognized actions count alike),
of the frames as the action events place them (``*_by_onset``: each change at its onset, and
with the segments decoder as revised), which is what a subscriber of the events ends up with.
The mean itself was fixed before any run; reading it on the events' frames rather than on the
frames as first reported was decided after held-out CMU figures of both had been seen
(docs/decisions/2026-12-24-decoder-default.md). The folds are those of ``--clustering auto``
(:func:`~primitives.evaluation.selection.score_folds`); each trains one vocabulary of the
settings as resolved for all the training data (the features and the unit derivation already
chosen), without behaviors, and decodes its held-out group with every candidate.

Where there is nothing to choose on (one group, no labels, vocabularies of whole segments,
which are not scored streamed), the training durations decide: the hysteresis decoder with the
largest M whose lag is at most a tenth of the units' median duration, else the majority
filter; the reason is recorded (``RecognizerSettings.decoder_reason``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from primitives.data.motion import Motion
from primitives.evaluation.choice import choose
from primitives.evaluation.report import RangeScores
from primitives.evaluation.selection import NoChoice, score_folds
from primitives.recognize.recognizer import OnlineRecognizer
from primitives.segment.spans import TrainingRange
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress, silent
from primitives.training.stages import train_fixed
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["CANDIDATES", "CRITERION", "by_durations", "criterion", "resolve_decoder"]

#: The candidates of ``auto``, by name, the default first.
CANDIDATES: dict[str, RecognizerSettings] = {
    "majority": RecognizerSettings(),
    **{f"hysteresis M={m}": RecognizerSettings(decoder="hysteresis", min_decisions=m) for m in (2, 3, 5, 8, 12)},
    **{f"duration {s}": RecognizerSettings(decoder="duration", duration_share=s) for s in (0.1, 0.25, 0.5)},
    **{f"evidence {c:g}": RecognizerSettings(decoder="evidence", switch_cost=c) for c in (1.0, 2.0, 4.0)},
    **{f"segments {c:g}": RecognizerSettings(decoder="segments", switch_cost=c) for c in (1.0, 2.0, 4.0)},
}
CRITERION = "mean of accuracy_known and edit_score as the events place the frames"


def criterion(scored: RangeScores, stream: bool) -> tuple[str, float | None]:
    """:data:`CRITERION` of one held-out group's scores (``None`` unscored: not streamed, or no
    frame of a known label)."""
    known, edit = scored.get("accuracy_known_by_onset"), scored.get("edit_score_by_onset")
    if not stream or known is None or edit is None:
        return CRITERION, None
    return CRITERION, (known + edit) / 2


def by_durations(vocab: Vocabulary) -> tuple[RecognizerSettings, str]:
    """The hysteresis decoder of the largest M whose lag is at most a tenth of the units' median
    duration, else the majority filter; and why."""
    frames = [u.median_frames for u in vocab.manifest.units if u.median_frames is not None]
    seconds = float(np.median(frames)) / vocab.manifest.fps if frames else 0.0
    for m in (12, 8, 5, 3):
        settings = RecognizerSettings(decoder="hysteresis", min_decisions=m)
        lag = OnlineRecognizer(vocab.with_recognizer(settings)).max_lag_seconds
        if lag <= seconds / 10:
            return settings, f"hysteresis M={m}: lag {lag:.2f} s, at most a tenth of the units' median {seconds:.2f} s"
    return RecognizerSettings(), f"majority: the units' median {seconds:.2f} s is too short for a hysteresis lag"


def resolve_decoder(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    vocab: Vocabulary,
    given: RecognizerSettings,
    progress: Progress | None = None,
) -> RecognizerSettings:
    """The candidate of the best held-out criterion for ``vocab``'s settings (``given``'s
    other fields kept), with ``decoder_reason`` saying how it was chosen or why by durations."""
    config: TrainerConfig = vocab.manifest.training.model_copy(update={"behavior_iterations": 0})
    names = list(CANDIDATES)
    source = vocab.novelty_source

    def trained(train_motions: list[Motion], train_ranges: list[TrainingRange]) -> Iterator[tuple[str, Vocabulary]]:
        fold = train_fixed(train_motions, train_ranges, config, _with(given, CANDIDATES[names[0]]), silent)
        if source is not None:
            # The fold's own novelty source, of the source's settings as resolved on all the data.
            update = {"behavior_iterations": 0}
            part = train_fixed(train_motions, train_ranges, source.manifest.training.model_copy(update=update),
                               source.recognizer, silent)  # fmt: skip
            fold = fold.with_novelty_source(part)
        for name in names:
            yield name, fold.with_recognizer(_with(given, CANDIDATES[name]))

    try:
        if vocab.manifest.segmentation != "windows":
            # Nothing is decoded: whole segments are classified one by one, not streamed.
            raise NoChoice("a vocabulary of whole segments is not scored streamed")
        per_fold, _, _ = score_folds(
            motions, ranges, config.selection_folds, trained, names, "decoder 'auto'", progress, "name the decoder",
            criterion, together=True,
        )  # fmt: skip
    except NoChoice as nothing:
        settings, why = by_durations(vocab)
        said = f"{why} (auto could not choose: {nothing})"
        return _with(given, settings).model_copy(update={"decoder_reason": said[:1000]})
    choice = choose(per_fold)
    shown = ", ".join(f"{name} {value:.3f}" for name, value in choice.means.items())
    folds = len(per_fold[names[0]])
    reason = f"{choice.chosen} (auto: {CRITERION} over {folds} held-out folds: {shown})"
    return _with(given, CANDIDATES[choice.chosen]).model_copy(update={"decoder_reason": reason[:1000]})


def _with(given: RecognizerSettings, candidate: RecognizerSettings) -> RecognizerSettings:
    """``given`` with ``candidate``'s decoder and decoder settings (``given``'s reason kept)."""
    update = candidate.decoding()
    del update["decoder_reason"]
    return given.model_copy(update=update)
