"""Behavior units and primitives on the synthetic performance (paper sections 5, 5.1, 6)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from primitives.data.synthetic import default_training_set, perform
from primitives.synthesis.behavior import link
from primitives.training.trainer import train
from primitives.vocab.arrays import behavior_entry
from primitives.vocab.vocabulary import Vocabulary


@pytest.fixture(scope="module")
def trained() -> tuple[Vocabulary, np.ndarray]:
    motions, ranges = default_training_set()
    truth = np.array([a.behavior for k in range(2) for a in perform(seed=k).actions])
    return train(motions, ranges), truth


def _majority(vocab: Vocabulary, truth: np.ndarray, behavior_id: int) -> tuple[str, float]:
    members = vocab.behavior.units == behavior_id
    label, count = Counter(truth[members]).most_common(1)[0]
    return label, count / members.sum()


def _cyclic(sequence: list[str], wanted: list[str]) -> bool:
    """``wanted`` occurs in ``sequence`` in this cyclic order (other entries may sit between)."""
    firsts = [sequence.index(w) for w in wanted]
    k = firsts.index(min(firsts))
    rotated = firsts[k:] + firsts[:k]
    return rotated == sorted(rotated)


def test_the_left_punch_is_a_behavior_of_its_actions_in_order(trained: tuple[Vocabulary, np.ndarray]) -> None:
    vocab, truth = trained
    names = vocab.unit_names
    punches = [b for b in vocab.behaviors if b.coherent and _majority(vocab, truth, b.id) >= ("punch_left", 0.9)]
    punches = [b for b in punches if _majority(vocab, truth, b.id)[0] == "punch_left"]
    assert punches, "no coherent behavior made of left-punch segments"
    actions = [names[a].split("#")[0] for a in punches[0].actions]
    assert {"reach_back_left", "punch_left", "return_left"} <= set(actions)
    assert _cyclic(actions, ["reach_back_left", "punch_left", "return_left"])


def test_a_group_of_semaphore_letters_alone_is_not_a_behavior(trained: tuple[Vocabulary, np.ndarray]) -> None:
    vocab, truth = trained
    alone = [b for b in vocab.behaviors if _majority(vocab, truth, b.id) == ("semaphore", 1.0)]
    assert alone
    assert not any(b.coherent for b in alone)


def test_semaphore_letters_are_never_the_largest_part_of_a_behavior(trained: tuple[Vocabulary, np.ndarray]) -> None:
    vocab, truth = trained
    for b in vocab.behaviors:
        label, share = _majority(vocab, truth, b.id)
        if label == "semaphore" and share >= 0.5:
            assert not b.coherent, behavior_entry(b, vocab.unit_names)


def test_both_punches_have_their_four_actions_in_order(trained: tuple[Vocabulary, np.ndarray]) -> None:
    vocab, truth = trained
    names = vocab.unit_names
    for side in ("left", "right"):
        found = [b for b in vocab.behaviors if b.coherent and _majority(vocab, truth, b.id)[0] == f"punch_{side}"]
        assert found
        actions = [names[a].split("#")[0] for a in found[0].actions]
        wanted = [f"assume_posture_{side}", f"reach_back_{side}", f"punch_{side}", f"return_{side}"]
        assert set(wanted) <= set(actions) and _cyclic(actions, wanted)


def test_groups_evolve_over_the_iterations(trained: tuple[Vocabulary, np.ndarray]) -> None:
    vocab, _ = trained
    history = vocab.manifest.behavior_history
    assert [h.embedding for h in history] == [2, 3, 4, 5]
    assert all(h.n_groups >= 1 for h in history)


def test_an_instantiated_behavior_is_continuous(trained: tuple[Vocabulary, np.ndarray]) -> None:
    vocab, _ = trained
    behavior = next(b for b in vocab.behaviors if b.coherent and len(b.actions) >= 3)
    for mode in ("traverse", "random"):
        actions = behavior.walk(9, mode=mode, seed=1)
        assert set(actions) <= set(behavior.actions)
        trajectory = link(vocab.primitives, actions, vocab.max_step)
        assert np.abs(np.diff(trajectory, axis=0)).max() <= vocab.max_step
    with pytest.raises(ValueError, match="actions is empty"):
        link(vocab.primitives, [], vocab.max_step)


def test_three_interleaved_parts_of_one_behavior_are_joined_and_the_trainer_says_how() -> None:
    """A behavior split three ways, each part bordering each other on half of its crossings,
    is one group at the joining share; two behaviors that only meet at their boundary are not."""
    from primitives.synthesis.behavior import JOIN_SHARE, merge_adjacent
    from primitives.training.config import TrainerConfig

    assert TrainerConfig().behavior_join_share == JOIN_SHARE
    # Behavior A in three parts of runs of three, each followed by each other part half the
    # time, then behavior B.
    parts = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 0, 0, 0, 2, 2, 2, 1, 1, 1] * 3 + [3] * 12)
    sequence = np.zeros(len(parts), dtype=np.int64)
    joined = merge_adjacent(parts, sequence)
    assert len(set(joined[:54].tolist())) == 1 and joined[54] != joined[0]
    strict = merge_adjacent(parts, sequence, share=0.7)
    assert len(set(strict[:54].tolist())) == 3  # the former share left the three parts apart
