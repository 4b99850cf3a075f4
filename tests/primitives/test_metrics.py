"""Evaluation metrics: AUROC, Hungarian-matched accuracy, and the temporal action segmentation metrics."""

from __future__ import annotations

import numpy as np
import pytest

from primitives.evaluation.metrics import auroc, hungarian_accuracy
from primitives.evaluation.segmental import edit_score, runs, segmental_counts, segmental_f1


def test_auroc_is_the_share_of_positive_negative_pairs_ordered_right() -> None:
    assert auroc([0.1, 0.2, 0.8, 0.9], [False, False, True, True]) == 1.0
    assert auroc([0.9, 0.8, 0.2, 0.1], [False, False, True, True]) == 0.0
    assert auroc([0.5, 0.5, 0.5, 0.5], [False, True, False, True]) == 0.5  # ties count half
    rng = np.random.default_rng(0)
    s, y = rng.normal(size=200), rng.random(200) < 0.3
    pairs = [(a > b) + 0.5 * (a == b) for a in s[y] for b in s[~y]]
    assert auroc(s, y) == pytest.approx(np.mean(pairs))
    assert auroc([0.1, 0.2], [False, False]) is None


def test_runs_edit_and_segmental_f1() -> None:
    truth = ["a"] * 10 + ["b"] * 10 + ["a"] * 10
    assert [(r.label, r.start, r.stop) for r in runs(truth)] == [("a", 0, 10), ("b", 10, 20), ("a", 20, 30)]
    assert edit_score(truth, truth) == 1.0 and segmental_f1(truth, truth, 0.5) == 1.0
    flicker = ["a"] * 9 + ["b"] + ["a"] + ["b"] * 9 + ["a"] * 10  # one frame off, then back
    assert edit_score(flicker, truth) == pytest.approx(1 - 2 / 5)  # two extra runs in five
    # The flicker's runs: a 0-9 (IoU .9), b 9-10, a 10-11, b 11-20 (.9), a 20-30: 3 TP, 2 FP.
    assert segmental_counts(flicker, truth, 0.5) == (3, 2, 0)
    assert segmental_f1(flicker, truth, 0.5) == pytest.approx(2 * 3 / (2 * 3 + 2))
    late = ["a"] * 16 + ["b"] * 10 + ["a"] * 4  # the b run 6 frames late: IoU 4/16
    assert segmental_counts(late, truth, 0.5) == (1, 2, 2)  # a 0-16 matches (10/16); b, a miss
    assert segmental_counts(late, truth, 0.1) == (3, 0, 0)
    with pytest.raises(ValueError, match="overlap must be in"):
        segmental_counts(truth, truth, 0.0)


def test_hungarian_accuracy_matches_one_to_one_and_over_segmentation_cannot_inflate_it() -> None:
    truth = np.repeat(["a", "b", "c"], 10)
    assert hungarian_accuracy(truth, np.repeat([7, 3, 5], 10)) == 1.0  # names do not matter
    # Each label split over two clusters: majority naming would call every frame right.
    split = np.concatenate([np.repeat([0, 1], 5), np.repeat([2, 3], 5), np.repeat([4, 5], 5)])
    assert hungarian_accuracy(truth, split) == 0.5
    # Two labels merged into one cluster: only one of them can take it.
    merged = np.repeat([0, 0, 1], 10)
    assert hungarian_accuracy(truth, merged) == pytest.approx(20 / 30)
    assert np.isnan(hungarian_accuracy([], []))
