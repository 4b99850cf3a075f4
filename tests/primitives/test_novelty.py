"""The relative novelty behind ``--novelty relative``: ``primitives.recognize.novelty``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from primitives.recognize.novelty import label_distances, relative_novelty, unit_labels


@given(
    st.lists(st.floats(0.01, 10.0), min_size=2, max_size=8),
    st.floats(0.1, 50.0),
)
def test_a_new_performers_larger_distances_leave_the_score_unchanged(row: list[float], k: float) -> None:
    by_label = np.array([row])
    score = relative_novelty(by_label)[0]
    assert 0 < score <= 1 + 1e-12
    assert relative_novelty(k * by_label)[0] == pytest.approx(score, rel=1e-9)


def test_one_clearly_nearest_label_scores_low_and_equal_labels_score_one() -> None:
    scores = relative_novelty(np.array([[0.1, 1.0, 1.0], [0.9, 1.0, 1.1], [2.0, 2.0, 2.0], [0.5, np.inf, np.inf]]))
    assert scores[0] < 0.2 < scores[1] < scores[2] == pytest.approx(1.0)
    assert scores[3] == 0.0  # no other label to compare with


def test_a_labels_distance_is_its_nearest_units() -> None:
    label_of = unit_labels(["Jog", "Squat", "Jog", "Twist"])
    assert label_of.tolist() == [0, 1, 0, 2]
    got = label_distances(np.array([[0.7, 0.2, 0.3, np.inf]]), label_of)
    np.testing.assert_array_equal(got, [[0.3, 0.2, np.inf]])
    with pytest.raises(ValueError, match="do not fit"):
        label_distances(np.zeros((1, 3)), label_of)


def test_a_relative_vocabulary_decides_unknown_by_the_score_and_keeps_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from primitives.data.synthetic import default_training_set, perform
    from primitives.recognize.recognizer import OnlineRecognizer, assign
    from primitives.training.trainer import TrainerConfig, train
    from primitives.vocab.vocabulary import Vocabulary

    motions, ranges = default_training_set()
    vocab = train(motions, ranges, TrainerConfig(behavior_iterations=0, novelty="relative"))
    threshold = vocab.manifest.stream_relative_unknown
    assert threshold is not None and 0 < threshold < 1 and vocab.manifest.relative_unknown is not None
    loaded = Vocabulary.load(vocab.save(tmp_path / "v.vocab"))
    assert loaded.runtime.reference(stream=True).relative_unknown == threshold
    # The live path (its compiled distances) and the batch path decide alike, by the score.
    rec = OnlineRecognizer(loaded, smooth_seconds=1e-6)  # each window's own decision
    label_of = loaded.runtime.reference(stream=True).label_of
    assert label_of is not None
    values = perform(seed=5).motion.values
    decided = 0
    for t, frame in enumerate(values[:900]):
        decision = rec.push(frame)
        if (t + 1) % rec.every:
            continue
        window = assign(loaded, rec._window.points(), stream=True, per_unit=True)[0]
        assert window.unit_distances is not None
        score = relative_novelty(label_distances(window.unit_distances, label_of))[0]
        assert (window.label == "unknown") == (score > threshold) == (decision.label == "unknown")
        decided += 1
    assert decided > 50


def test_novelty_auto_takes_the_rule_that_recognizes_the_held_out_group_best(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from primitives.data.synthetic import default_training_set
    from primitives.evaluation.novelty_choice import with_novelty
    from primitives.training.trainer import TrainerConfig, train
    from primitives.vocab.vocabulary import Vocabulary

    motions, ranges = default_training_set()  # two performances, each its own group
    vocab = train(motions, ranges, TrainerConfig(behavior_iterations=0, novelty="auto"))
    reason = vocab.manifest.novelty_reason
    assert "over 2 held-out folds" in reason, reason
    scores = {name: float(reason.split(f"{name} ")[-1].split(",")[0].rstrip(")")) for name in ("distance", "relative")}
    chosen = reason.split(" (auto")[0]
    assert chosen == vocab.manifest.training.novelty and scores[chosen] == max(scores.values())
    has_thresholds = vocab.manifest.stream_relative_unknown is not None
    assert has_thresholds == (chosen == "relative")
    assert Vocabulary.load(vocab.save(tmp_path / "v.vocab")).manifest.novelty_reason == reason
    # Dropping the relative thresholds gives the distance rule; a distance vocabulary cannot go back.
    plain = with_novelty(vocab, "distance")
    assert plain.manifest.relative_unknown is None and plain.runtime.reference(stream=True).relative_unknown is None
    with pytest.raises(ValueError, match="trained without the relative novelty"):
        with_novelty(plain, "relative")


@settings(deadline=None)  # the first call compiles the kernel
@given(
    st.lists(st.one_of(st.floats(0.0, 5.0), st.just(float("inf"))), min_size=1, max_size=12),
    st.integers(0, 2**16),
)
def test_one_windows_compiled_score_is_the_batch_one(row: list[float], seed: int) -> None:
    from primitives.recognize.kernels import relative_score

    by_unit = np.array(row)
    label_of = np.random.default_rng(seed).integers(0, 4, size=by_unit.size).astype(np.int64)
    want = relative_novelty(label_distances(by_unit[None, :], label_of))[0]
    assert relative_score(by_unit, label_of) == pytest.approx(want, rel=1e-12, abs=1e-12)
    with pytest.raises(ValueError, match="must be"):
        relative_score(by_unit, label_of.astype(np.int32))


def test_the_rules_own_auroc_is_reported_beside_the_distances() -> None:
    from primitives.data.synthetic import default_training_set, perform
    from primitives.evaluation.scoring import score_ranges
    from primitives.training.trainer import TrainerConfig, train

    motions, ranges = default_training_set()
    seen = [r for r in ranges if not str(r.label).startswith("dance")]  # the dance is unseen
    test = perform(seed=5)
    scores = {}
    for rule in ("distance", "relative"):
        vocab = train(motions, seen, TrainerConfig(behavior_iterations=0, novelty=rule))
        scores[rule] = score_ranges(vocab, [test.motion], test.ranges(), stream=True)
    assert scores["distance"]["unknown_auroc_rule"] == scores["distance"]["unknown_auroc"]
    relative = scores["relative"]
    assert relative["unknown_auroc_rule"] is not None and relative["unknown_auroc"] is not None
    assert relative["unknown_auroc_rule"] != relative["unknown_auroc"]
    assert relative["unknown_auroc_rule"] > 0.5  # the relative score tells dance from the rest
