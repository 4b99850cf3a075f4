"""The one rule of a nested choice: the best inner mean, then the smallest size, then the first."""

from __future__ import annotations

import pytest

from primitives.evaluation.choice import choose, take


def test_the_best_mean_wins_and_ties_go_to_the_smaller_then_the_first() -> None:
    assert take({"a": 0.8, "b": 0.9}) == "b"
    assert take({"a": 0.9, "b": 0.9}) == "a"
    assert take({"a": 0.9, "b": 0.9}, {"a": 12.0, "b": 7.0}) == "b"
    assert take({"a": 0.9, "b": 0.9 - 1e-15}, {"a": 12.0, "b": 7.0}) == "b"  # equal to rounding
    assert take({"a": 0.9, "b": 0.8999}, {"a": 12.0, "b": 7.0}) == "a"


def test_choose_averages_the_folds_and_the_sizes() -> None:
    choice = choose({"sweep": [0.7, 0.9], "ward": [0.8, 0.8]}, {"sweep": [10, 14], "ward": [9, 9]})
    assert choice.chosen == "ward" and choice.means == pytest.approx({"sweep": 0.8, "ward": 0.8})
    assert choice.sizes == {"sweep": 12.0, "ward": 9.0}
    assert choose({"x": [1.0]}, {"x": 3.0}).sizes == {"x": 3.0}


def test_bad_candidates_are_refused() -> None:
    with pytest.raises(ValueError, match="must name the same candidates"):
        take({"a": 1.0}, {"b": 1.0})
    with pytest.raises(ValueError, match=r"candidate\(s\) \['b'\] have no fold"):
        choose({"a": [1.0], "b": []})
