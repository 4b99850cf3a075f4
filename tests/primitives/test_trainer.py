"""Deriving units: on the synthetic performance, and input validation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from primitives.data.motion import Motion
from primitives.data.synthetic import ADONIS_CHANNELS, PROGRAM, perform
from primitives.evaluation.contract import unit_agreement
from primitives.segment.spans import TrainingRange
from primitives.training.trainer import TrainerConfig, train


@pytest.fixture(scope="module")
def performance():  # type: ignore[no-untyped-def]
    return perform(seed=0)


def test_units_of_the_synthetic_performance_follow_its_actions(performance) -> None:  # type: ignore[no-untyped-def]
    vocab = train([performance.motion], performance.ranges(), TrainerConfig(segmentation="labels"))
    agreement = unit_agreement(vocab)
    assert agreement["ari"] > 0.5 and agreement["nmi"] > 0.75
    names = {u.name.split("#")[0] for u in vocab.manifest.units}
    assert {"punch_left", "punch_right", "reach_back_left", "reach_back_right"} <= names
    # Every training point belongs to a unit; units are numbered by size.
    sizes = [u.size for u in vocab.manifest.units]
    assert sum(sizes) == vocab.manifest.n_points and sizes == sorted(sizes, reverse=True)


def test_ward_units_take_the_count_of_best_silhouette_or_the_one_given(  # type: ignore[no-untyped-def]
    performance, tmp_path
) -> None:
    from primitives.vocab.vocabulary import Vocabulary

    vocab = train([performance.motion], performance.ranges(), TrainerConfig(segmentation="labels", clustering="ward"))
    assert vocab.manifest.clustering.method == "ward"
    assert vocab.manifest.clustering.k == vocab.n_units >= 2
    assert unit_agreement(vocab)["ari"] > 0.5
    # The count is the data's, not the labels' (the labels only name the units).
    blank = [TrainingRange(r.motion, r.start, r.stop, None) for r in performance.ranges()]
    unlabelled = train([performance.motion], blank, TrainerConfig(segmentation="labels", clustering="ward"))
    assert np.array_equal(vocab.units, unlabelled.units)
    six = TrainerConfig(segmentation="labels", clustering="ward", n_clusters=6)
    told = train([performance.motion], performance.ranges(), six)
    assert told.n_units == told.manifest.clustering.k == 6
    loaded = Vocabulary.load(told.save(tmp_path / "ward.vocab"))
    assert loaded.manifest.clustering == told.manifest.clustering


def test_labels_do_not_change_the_units(performance) -> None:  # type: ignore[no-untyped-def]
    labelled = train([performance.motion], performance.ranges(), TrainerConfig(segmentation="labels"))
    blank = [TrainingRange(r.motion, r.start, r.stop, None) for r in performance.ranges()]
    unlabelled = train([performance.motion], blank, TrainerConfig(segmentation="labels"))
    assert np.array_equal(labelled.units, unlabelled.units)
    assert all(u.name.startswith("unit-") for u in unlabelled.manifest.units)


def test_windows_mode_makes_overlapping_points_in_sequence(performance) -> None:  # type: ignore[no-untyped-def]
    vocab = train([performance.motion], performance.ranges(), TrainerConfig(segmentation="windows"))
    assert vocab.manifest.segmentation == "windows"
    assert vocab.manifest.window_frames == 30 and vocab.manifest.hop_frames == 6
    # One sequence per contiguous stretch of labelled actions: each behavior instance (the
    # performer relaxes, unlabelled, between them); windows never straddle a gap.
    instances = len({a.instance for a in performance.actions})
    assert np.array_equal(np.unique(vocab.points.sequence), np.arange(instances))
    assert np.all(np.diff(vocab.points.sequence) >= 0)
    counts = vocab.manifest.substructures[0].graph
    assert counts["atn_edges"] == vocab.manifest.n_points - instances and counts["ctn_edges"] > 0


def test_velocity_segmentation_cuts_near_action_boundaries(performance) -> None:  # type: ignore[no-untyped-def]
    vocab = train([performance.motion], None, TrainerConfig(segmentation="velocity"))
    cuts = vocab.points.segments[1:, 1]
    truth = np.array([a.start for a in performance.actions[1:]])
    # Most automatic cuts fall within 0.25 s of a true action boundary.
    near = np.min(np.abs(cuts[:, None] - truth[None, :]), axis=1) <= 0.25 * performance.motion.fps
    assert near.mean() > 0.6


def test_input_errors_name_what_is_wrong() -> None:
    a = Motion(np.zeros((50, 20)), ADONIS_CHANNELS, 60.0, name="a")
    b = Motion(np.zeros((50, 19)), ADONIS_CHANNELS[:19], 60.0, name="b")
    with pytest.raises(ValueError, match="motion 'b' has another channel layout than 'a'"):
        train([a, b])
    with pytest.raises(ValueError, match=r"range \[10, 80\) is outside motion 'a' \(50 frames\)"):
        train([a], [TrainingRange(0, 10, 80, "x")])
    with pytest.raises(ValueError, match="motions is empty"):
        train([])
    with pytest.raises(ValueError, match="only 1 training segments"):
        train([a], [TrainingRange(0, 0, 50, "x")], TrainerConfig(segmentation="labels"))
    with pytest.raises(ValueError, match="n_neighbors"):
        TrainerConfig(n_neighbors=0)


def test_the_unknown_threshold_is_calibrated_across_groups() -> None:
    """Two takes of one performer lie close; another performer farther: the threshold follows the groups."""
    from primitives.training.calibration import _unknown_distance
    from primitives.training.segmentation import motion_groups

    rng = np.random.default_rng(0)
    base = rng.normal(size=(40, 3))
    takes = [base, base + 0.01, base + 1.0, base + 1.01]  # two takes of alice, two of bob
    body = np.vstack(takes)
    motions = np.repeat(np.arange(4), 40)
    sequence = motions.copy()
    config = TrainerConfig()
    ranges = [TrainingRange(m, group=name) for m, name in enumerate(["alice", "alice", "bob", "bob"])]
    groups = motion_groups(ranges, 4)
    assert groups.tolist() == [0, 0, 1, 1]
    by_motion = _unknown_distance(body, motions, motions, sequence, 0, config)
    by_group = _unknown_distance(body, groups[motions], motions, sequence, 0, config)
    # Another take of the same performer is near; another performer is not.
    assert by_motion == pytest.approx(0.01 * np.sqrt(3)) and by_group > 0.5 > 20 * by_motion
    # Every point's other-performer distance counts, though its nearest points are all its own.
    apart = np.sqrt(((body[:, None, :] - body[None, :, :]) ** 2).sum(-1))
    apart[groups[motions][:, None] == groups[motions][None, :]] = np.inf
    assert by_group == pytest.approx(np.quantile(apart.min(axis=1), config.unknown_quantile))
    # Without groups every motion is its own group: the threshold of before.
    assert motion_groups([TrainingRange(0), TrainingRange(1), TrainingRange(2)], 3).tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match="motion 0 is in groups 'alice' and 'bob'"):
        motion_groups([TrainingRange(0, 0, 5, group="alice"), TrainingRange(0, 5, 9, group="bob")], 1)


def test_the_conformal_threshold_keeps_new_known_motion_below_the_target_rate() -> None:
    from primitives.training.calibration import _unknown_distance, conformal_threshold

    # The ceil((n + 1)(1 - rate))-th smallest score; the largest when that passes n.
    assert conformal_threshold(np.arange(1.0, 101.0)[::-1], 0.1) == 91.0
    assert conformal_threshold(np.arange(1.0, 20.0), 0.05) == 19.0
    assert conformal_threshold(np.arange(1.0, 6.0), 0.05) == 5.0
    # Exchangeable new scores exceed it at a rate within [rate - 1 / (n + 1), rate].
    rng = np.random.default_rng(3)
    n, rate, trials = 49, 0.1, 4000
    calib = rng.gamma(2.0, size=(trials, n))
    new = rng.gamma(2.0, size=trials)
    exceeded = np.mean([x > conformal_threshold(c, rate) for c, x in zip(calib, new, strict=True)])
    assert rate - 1 / (n + 1) - 0.015 < exceeded < rate + 0.015
    for bad in ([], [1.0, np.inf]):
        with pytest.raises(ValueError, match="scores must be finite"):
            conformal_threshold(np.array(bad), 0.1)
    with pytest.raises(ValueError, match="rate must be in"):
        conformal_threshold(np.ones(3), 1.0)
    # Through the trainer's setting: a lower target rate, a wider threshold.
    body = rng.normal(size=(200, 4))
    motions = np.repeat(np.arange(10), 20)
    strict, loose = (
        _unknown_distance(body, motions, motions, motions, 0, TrainerConfig(false_unknown=rate)) for rate in (0.01, 0.3)
    )
    assert strict > loose
    with pytest.raises(ValueError, match="false_unknown"):
        TrainerConfig(false_unknown=0.0)


def test_group_calibration_keeps_every_training_group_below_the_stated_rate() -> None:
    from primitives.training.calibration import _unknown_distance, conformal_threshold, group_threshold

    # Three groups, one lying farther from the others (a performer unlike the rest): the pooled
    # quantile calls a fifth of that group unknown; each group's own level, then the largest,
    # keeps every group within the rate.
    rng = np.random.default_rng(5)
    groups = np.repeat(np.arange(3), 200)
    scores = rng.gamma(4.0, size=600) * np.where(groups == 2, 1.6, 1.0)
    pooled = float(np.quantile(scores, 0.95))
    by_groups = group_threshold(scores, groups, lambda s: float(np.quantile(s, 0.95)))
    assert np.mean(scores[groups == 2] > pooled) > 0.1
    assert all(np.mean(scores[groups == g] > by_groups) <= 0.05 for g in range(3))
    assert by_groups == float(np.quantile(scores[groups == 2], 0.95))
    rate = 0.05
    assert group_threshold(scores, groups, lambda s: conformal_threshold(s, rate)) == max(
        conformal_threshold(scores[groups == g], rate) for g in range(3)
    )
    with pytest.raises(ValueError, match="one shape"):
        group_threshold(scores, groups[:-1], np.max)
    # Through the trainer's setting: the same points, a wider threshold; with one group (its
    # motions held apart), the pooled threshold.
    body = rng.normal(size=(300, 4)) * np.repeat([1.0, 1.0, 2.0], 100)[:, None]
    three = np.repeat(np.arange(3), 100)
    pooled_distance, group_distance = (
        _unknown_distance(body, three, three, three, 0, TrainerConfig(unknown_calibration=way))
        for way in ("pooled", "groups")
    )
    assert group_distance > pooled_distance
    one = np.zeros(300, dtype=np.int64)
    assert _unknown_distance(body, one, three, three, 0, TrainerConfig(unknown_calibration="groups")) == (
        _unknown_distance(body, one, three, three, 0, TrainerConfig())
    )


def test_a_vocabulary_calibrated_by_group_keeps_its_setting_and_a_wider_threshold(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from primitives.data.synthetic import default_training_set
    from primitives.vocab.vocabulary import Vocabulary

    motions, ranges = default_training_set()  # two performances, each its own group
    trained = {
        way: train(motions, ranges, TrainerConfig(behavior_iterations=0, novelty="relative", unknown_calibration=way))
        for way in ("pooled", "groups")
    }
    pooled, groups = (trained[way].manifest for way in ("pooled", "groups"))
    # The largest group's level is never below the pooled one (a mixture's quantile lies
    # within its parts'), and above it where the groups differ.
    for name in ("unknown_distance", "stream_unknown_distance", "relative_unknown", "stream_relative_unknown"):
        assert getattr(groups, name) > getattr(pooled, name), name  # the performances differ
    assert groups.training.unknown_calibration == "groups"
    loaded = Vocabulary.load(trained["groups"].save(tmp_path / "v.vocab"))
    assert loaded.manifest.training.unknown_calibration == "groups"
    assert loaded.manifest.stream_relative_unknown == groups.stream_relative_unknown


def test_labelled_units_are_the_labels(performance) -> None:  # type: ignore[no-untyped-def]
    from primitives.data.labels import LabelRow
    from primitives.data.loading import LabeledData
    from primitives.evaluation.contract import evaluate_vocabulary

    config = TrainerConfig(segmentation="labels", units="labels")
    ranges = performance.ranges()
    vocab = train([performance.motion], ranges, config)
    assert vocab.manifest.clustering.method == "labels"
    assert vocab.n_units == len({r.label for r in ranges})
    assert all(u.purity == 1.0 and "#" not in u.name for u in vocab.manifest.units)
    agreement = unit_agreement(vocab)
    assert agreement["ari"] == agreement["hungarian_accuracy"] == agreement["hungarian_accuracy_per_motion"] == 1.0
    test = perform(seed=9)
    rows = [LabelRow(Path("test"), r.label or "", r.start, r.stop, i, "g") for i, r in enumerate(test.ranges())]
    scored = evaluate_vocabulary(vocab, LabeledData([test.motion], test.ranges(), rows))
    assert scored["units"] == "labels" and scored["accuracy"] > 0.9
    blank = [TrainingRange(r.motion, r.start, r.stop, None) for r in ranges]
    with pytest.raises(ValueError, match="units 'labels' needs a label on every training point"):
        train([performance.motion], blank, config)


def test_unit_durations_are_the_median_runs_of_consecutive_points() -> None:
    from primitives.segment.spans import Segment
    from primitives.training.units import median_run_frames

    # Windows of 10 frames every 5 on one sequence (units 0 0 0 1 0), then a second sequence.
    segments = [Segment(0, 5 * i, 5 * i + 10, None) for i in range(5)] + [Segment(1, 0, 10, None)]
    units = np.array([0, 0, 0, 1, 0, 1])
    sequence = np.array([0, 0, 0, 0, 0, 1])
    # Unit 0: runs of frames 0-20 and 20-30 (20 and 10 frames); unit 1: 15-25 and 0-10.
    assert median_run_frames(units, segments, sequence) == {0: 15.0, 1: 10.0}


def test_the_vocabulary_keeps_each_units_duration(synthetic_vocab) -> None:  # type: ignore[no-untyped-def]
    durations = [u.median_frames for u in synthetic_vocab.manifest.units]
    assert all(d is not None and d >= 1 for d in durations)
    fps = synthetic_vocab.manifest.fps
    # The synthetic performer's actions last 0.3-1.5 s.
    assert 0.2 * fps <= float(np.median([d for d in durations if d is not None])) <= 2.0 * fps


def test_a_new_actor_of_known_actions_is_accepted_and_an_unseen_action_rejected() -> None:
    """Three actors, each with their own posture offsets over two takes; a fourth is new.

    Calibrated across actors, the new actor's known actions are rarely called unknown; calibrated
    across takes (every file its own group), a new actor's offsets make many of them unknown. A
    wave no actor performed in training is rejected either way.
    """
    import dataclasses

    from primitives.recognize.recognizer import OnlineRecognizer
    from primitives.vocab.vocabulary import UNKNOWN, Vocabulary, base_label

    program = tuple((b, r) for b, r in PROGRAM if b != "wave_both")
    rng = np.random.default_rng(0)
    n_channels = perform(seed=0).motion.values.shape[1]
    motions, ranges = [], []
    for a, actor in enumerate("abc"):
        offset = rng.normal(scale=5.0, size=n_channels)  # degrees, this actor's posture
        for take in range(2):
            p = perform(program=program, seed=10 * a + take)
            index = len(motions)
            motions.append(dataclasses.replace(p.motion, values=p.motion.values + offset, name=f"{actor}{take}"))
            ranges += [dataclasses.replace(r, group=actor) for r in p.ranges(index)]
    config = TrainerConfig(behavior_iterations=0)
    by_actor = train(motions, ranges, config)
    by_take = train(motions, [dataclasses.replace(r, group=None) for r in ranges], config)
    new = perform(seed=100)
    values = new.motion.values + rng.normal(scale=5.0, size=n_channels)
    truth = np.full(new.motion.n_frames, "", dtype=object)
    for action in new.actions:
        truth[action.start : action.stop] = action.action
    known, unseen = (truth != "") & (truth != "wave_both"), truth == "wave_both"

    def unknown_share(vocab: Vocabulary, frames: np.ndarray) -> float:
        recognizer = OnlineRecognizer(vocab)
        labels = np.array([base_label(recognizer.push(f).label) for f in values], dtype=object)
        return float(np.mean(labels[frames] == UNKNOWN))

    accepted_by_actor, accepted_by_take = unknown_share(by_actor, known), unknown_share(by_take, known)
    assert accepted_by_actor < 0.1 and accepted_by_take > 2 * accepted_by_actor
    assert unknown_share(by_actor, unseen) > 0.5
