"""Deriving a vocabulary from motion: the offline method of Jenkins & Matarić (IROS 2002), in stages.

| stage | function | result |
| --- | --- | --- |
| represent | :func:`~primitives.training.representation.represent` | per-frame features per substructure |
| segment | :func:`~primitives.training.segmentation.segment` | training points, sequences, window settings |
| embed | :func:`~primitives.training.embedding.embed` | ST-Isomap per substructure, body level |
| cluster | :func:`~primitives.training.units.cluster` | action units, named by their members' labels |
| calibrate | :func:`~primitives.training.calibration.calibrate` | unknown thresholds, stream reference |
| generalize | :func:`~primitives.training.generalization.primitives`, ``behaviors`` | action and behavior primitives |
| assemble | :func:`assemble` | the :class:`~primitives.vocab.vocabulary.Vocabulary` |

With ``features="auto"`` the representation is chosen first, the same way
(:func:`~primitives.evaluation.features_choice.resolve_features`: rotations or positions, each
trained on all but one group and scored on it). With ``clustering="auto"`` (the default) a stage comes first:
:func:`~primitives.evaluation.selection.resolve_clustering` picks the unit derivation by
leave-one-group-out over the labelled training data, training each candidate with
:func:`~primitives.training.stages.iter_candidates`; without labels or groups to hold out it
takes sweep-and-prune. The stages themselves are :mod:`primitives.training.stages`.

With ``RecognizerSettings(decoder="auto")`` the stream decoder is chosen last, on the same
kind of folds (:func:`~primitives.evaluation.decoder_choice.resolve_decoder`).

Labels, when given, only name the units (the majority label of each unit's members); they play
no part in deriving them (with ``clustering="auto"`` they score the candidate derivations).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from primitives.data.motion import Motion
from primitives.errors import SettingsError
from primitives.evaluation.decoder_choice import resolve_decoder
from primitives.evaluation.features_choice import resolve_features, train_resolved
from primitives.evaluation.novelty_choice import resolve_novelty
from primitives.segment.spans import TrainingRange
from primitives.training.config import TrainerConfig
from primitives.training.progress import Progress, silent
from primitives.training.representation import check_motions
from primitives.training.stages import assemble, iter_candidates, train_candidates
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary

__all__ = ["Progress", "TrainerConfig", "assemble", "iter_candidates", "train", "train_candidates"]


def train(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange] | None = None,
    config: TrainerConfig | None = None,
    progress: Progress | None = None,
    recognizer: RecognizerSettings | None = None,
) -> Vocabulary:
    """Derive a vocabulary of action units, action primitives and behaviors.

    Parameters
    ----------
    motions : sequence of Motion
        Training motions, all with one channel layout and frame rate.
    ranges : sequence of TrainingRange, optional
        What to train on (with labels to name units); default: every motion whole, unlabeled.
    config : TrainerConfig, optional
    progress : callable(stage, fraction), optional
        Called as training advances.
    recognizer : RecognizerSettings, optional
        Stored in the vocabulary for the recognizer.

    Returns
    -------
    Vocabulary
    """
    config = config or TrainerConfig()
    report = progress or silent
    check_motions(motions)
    if config.novelty_features != "same" and config.novelty == "auto":
        raise SettingsError(
            f"novelty_features {config.novelty_features!r} needs a named novelty rule "
            "(novelty 'auto' chooses on folds without the novelty source)"
        )
    ranges = list(ranges) if ranges is not None else [TrainingRange(i) for i in range(len(motions))]
    reason, clustering = "", None
    novelty_auto = config.novelty == "auto"
    given = recognizer or RecognizerSettings()
    auto = given.decoder == "auto"
    # The decoder takes no part in training: trained with the default (and the features and
    # units chosen with it), chosen afterwards.
    stored = given.model_copy(update={"decoder": "majority"}) if auto else given
    if config.features == "auto":
        # Chosen under the distance rule when the rule is chosen too (afterwards).
        base = config.model_copy(update={"novelty": "distance"}) if novelty_auto else config
        chosen, reason, clustering = resolve_features(motions, ranges, base, stored, report)
        config = config.model_copy(update={"features": chosen})
    if novelty_auto:
        # Both rules' thresholds calibrated; the choice drops the other's.
        config = config.model_copy(update={"novelty": "relative"})
    vocab = train_resolved(motions, ranges, config, stored, report, clustering)
    if reason:
        vocab = replace(vocab, manifest=vocab.manifest.model_copy(update={"features_reason": reason[:1000]}))
    if novelty_auto:
        vocab = resolve_novelty(motions, ranges, vocab, report)
    if config.novelty_features not in ("same", config.features):
        vocab = vocab.with_novelty_source(_novelty_source(motions, ranges, config, stored, report))
    if auto:
        vocab = vocab.with_recognizer(resolve_decoder(motions, ranges, vocab, given, report))
    return vocab


def _novelty_source(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    recognizer: RecognizerSettings,
    report: Progress,
) -> Vocabulary:
    """The vocabulary of ``config.novelty_features`` on the same data whose novelty decides
    ``unknown`` (no behaviors: it only tells known motion from unseen)."""
    update = {"features": config.novelty_features, "novelty_features": "same", "behavior_iterations": 0}
    return train_resolved(motions, ranges, config.model_copy(update=update), recognizer, report)
