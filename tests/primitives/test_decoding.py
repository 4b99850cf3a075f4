"""Decoders of the window decisions: the majority filter, the hysteresis, duration and evidence decoders."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from primitives.evaluation.segmental import runs
from primitives.recognize.decision import Decision
from primitives.recognize.decoding import (
    DurationDecoder,
    EvidenceDecoder,
    HysteresisDecoder,
    MajorityDecoder,
    decisions_to_change,
    state_scores,
)


def _decision(label: str) -> Decision:
    return Decision(label, ord(label[0]) % 7, 1.0, 0.5, np.zeros(2))


@given(st.lists(st.sampled_from(["a", "b", "c", "unknown"]), min_size=1, max_size=200), st.integers(1, 6))
def test_the_hysteresis_decoder_never_changes_faster_than_its_minimum(labels: list[str], m: int) -> None:
    decoder = HysteresisDecoder(m)
    out = [decoder.push(_decision(label)).label for label in labels]
    reported = runs(out)
    # Every reported action but the last (still going) lasts at least m decisions.
    assert all(r.stop - r.start >= m for r in reported[1:-1])
    if len(reported) > 1:
        assert reported[0].stop - reported[0].start >= 1
    # A change is reported exactly when a label has been decided m times in a row.
    for r in reported[1:]:
        assert labels[r.start - m + 1 : r.start + 1] == [r.label] * m


def test_a_stray_window_never_shows_and_a_real_change_comes_after_the_lag() -> None:
    decoder = HysteresisDecoder(3)
    raw = ["a"] * 5 + ["b"] + ["a"] * 4 + ["unknown"] * 2 + ["a"] + ["c"] * 6
    out = [decoder.push(_decision(label)).label for label in raw]
    assert out == ["a"] * 15 + ["c"] * 4  # the stray b and the short unknown never show
    with pytest.raises(ValueError, match="min_decisions must be >= 1"):
        HysteresisDecoder(0)


def test_units_of_one_label_are_one_action_to_the_hysteresis_decoder() -> None:
    units = {"a": 0, "a#2": 1, "b": 2, "b#2": 3}

    def window(name: str) -> Decision:
        return Decision(name, units[name], 1.0, 0.5, np.zeros(2))

    decoder = HysteresisDecoder(3)
    raw = ["a", "a#2", "a", "a#2", "a#2", "b", "b#2", "b", "a"]
    out = [decoder.push(window(name)) for name in raw]
    # Moving between a's units continues a, reported as the unit it began with; b's two units
    # make one streak of three.
    assert [(d.label, d.unit) for d in out] == [("a", 0)] * 7 + [("b", 2)] * 2
    assert decoder.onset == 3  # b began with its streak's first window, three decisions back


def test_the_majority_decoder_holds_the_most_frequent_recent_label() -> None:
    decoder = MajorityDecoder(3)
    out = [decoder.push(_decision(label)).label for label in ["a", "a", "b", "b", "b", "a"]]
    assert out == ["a", "a", "a", "b", "b", "b"]


_UNITS = {"a": 0, "b": 1, "c": 2, "unknown": -1}


def _unit_decision(label: str) -> Decision:
    return Decision(label, _UNITS[label], 1.0, 0.5, np.zeros(2))


@given(
    st.lists(st.sampled_from(list(_UNITS)), min_size=1, max_size=200),
    st.lists(st.integers(1, 6), min_size=3, max_size=3),
    st.integers(1, 6),
)
def test_the_duration_decoder_changes_to_a_unit_only_after_its_own_count(
    labels: list[str], per_unit: list[int], to_unknown: int
) -> None:
    decoder = DurationDecoder(per_unit, to_unknown)
    out = [decoder.push(_unit_decision(label)).label for label in labels]
    reported = runs(out)
    for r in reported[1:]:
        m = to_unknown if r.label == "unknown" else per_unit[_UNITS[r.label]]
        # Reported exactly when the new label has been decided its own count of times in a row.
        assert labels[r.start - m + 1 : r.start + 1] == [r.label] * m
    # A reported action lasts at least the count of the label that ends it.
    for r, following in itertools.pairwise(reported[1:]):
        m = to_unknown if following.label == "unknown" else per_unit[_UNITS[following.label]]
        assert r.stop - r.start >= m
    assert decoder.max_lag_decisions == max([*per_unit, to_unknown]) - 1


def test_a_long_action_must_persist_longer_than_a_short_one() -> None:
    # Unit a lasts 12 decisions in training, unit b 2: half of each is needed to change.
    counts = decisions_to_change([144.0, 24.0, None], share=0.5, every=12, fallback=3)
    assert counts == [6, 1, 3]
    decoder = DurationDecoder(counts, to_unknown=2)
    raw = ["b"] * 3 + ["a"] * 5 + ["b"] + ["a"] * 6 + ["unknown"] + ["c"] * 3
    out = [decoder.push(_unit_decision(label)).label for label in raw]
    # Five a's are not enough, six are; one unknown is not enough; c (no duration) needs the fallback 3.
    assert out == ["b"] * 14 + ["a"] * 4 + ["c"]
    assert decisions_to_change([1e9, 1.0, None], 1.0, 1, 3) == [100, 1, 3]
    assert decisions_to_change([1e9, 1.0, None], 1.0, 1, 3, most=2) == [2, 1, 2]
    with pytest.raises(ValueError, match="share must be in"):
        decisions_to_change([10.0], 0.0, 1, 3)
    with pytest.raises(ValueError, match="counts must be >= 1"):
        DurationDecoder([0], 1)


@given(
    st.lists(st.sampled_from(["a", "b", "c", "unknown"]), min_size=1, max_size=200),
    st.integers(1, 6),
    st.sampled_from(["majority", "hysteresis"]),
)
def test_the_onset_of_a_reported_change_is_where_its_evidence_began(labels: list[str], n: int, kind: str) -> None:
    decoder = MajorityDecoder(n) if kind == "majority" else HysteresisDecoder(n)
    reported, onsets = [], []
    for label in labels:
        reported.append(decoder.push(_decision(label)).label)
        onsets.append(decoder.onset)
    for i, onset in enumerate(onsets):
        changed = i == 0 or reported[i] != reported[i - 1]
        if not changed:
            assert onset == onsets[i - 1] + 1  # the same action's onset, one decision further back
            continue
        # The decision at the onset named the new action, and it lies within the decoder's view.
        assert 0 <= onset <= n - 1 and labels[i - onset] == reported[i]
        if kind == "hysteresis" and i > 0:
            assert onset == n - 1 and labels[i - onset : i + 1] == [reported[i]] * n


_NAMES = ["a", "b", "a#2", "c"]


def _window(unit: int, near: float = 0.5, far: float = 1.0) -> Decision:
    """A window ``near`` unit ``unit`` (-1: unknown, every unit at ``far`` > 1) and ``far`` from the others."""
    distances = np.full(len(_NAMES), far)
    if unit >= 0:
        distances[unit] = near
    label = _NAMES[unit] if unit >= 0 else "unknown"
    return Decision(label, unit, 1.0, float(distances.min()), np.zeros(2), distances)


def _windows_of(rows: list[list[float]]) -> list[Decision]:
    """Window decisions of rows of distances to every unit (the nearest unit's; unknown beyond 1)."""
    windows = []
    for row in rows:
        d = np.array(row)
        unit = int(d.argmin()) if d.min() <= 1.0 else -1
        windows.append(Decision(_NAMES[unit] if unit >= 0 else "unknown", unit, 1.0, float(d.min()), np.zeros(2), d))
    return windows


def test_the_evidence_decoder_weighs_a_change_against_its_cost() -> None:
    # Each window of b gains 1 - 0.25 = 0.75 on a: one is not enough against a cost of 1, two are.
    decoder = EvidenceDecoder(_NAMES, switch_cost=1.0, max_decisions=8)
    out = [decoder.push(_window(u)).label for u in [0] * 5 + [1] + [0] * 3 + [1, 1, 1]]
    assert out == ["a"] * 10 + ["b", "b"]
    assert decoder.onset == 2  # the path entered b at its first window of the three
    # A window far from every unit gains 4 - 1 = 3 for unknown: reported at once.
    assert decoder.push(_window(-1, far=3.0)).label == "unknown" and decoder.onset == 0
    # A window barely nearer another unit never shows, however long it lasts, until the bound.
    decoder = EvidenceDecoder(_NAMES, switch_cost=1.0, max_decisions=4)
    decoder.push(_window(0))
    out = [decoder.push(_window(3, near=0.99, far=1.0)).label for _ in range(4)]
    assert out == ["a", "a", "a", "c"]  # the fourth in a row: the lag's bound
    assert decoder.onset == 3 and decoder.max_lag_decisions == 3
    with pytest.raises(ValueError, match="switch_cost must be a positive number"):
        EvidenceDecoder(_NAMES, 0.0, 3)
    with pytest.raises(ValueError, match="needs the distances to all 4 units"):
        decoder.push(_decision("a"))


def test_the_evidence_decoder_reports_a_labels_run_as_one_unit() -> None:
    # Units a and a#2 are one label: windows alternating between them are one run, of the first.
    decoder = EvidenceDecoder(_NAMES, switch_cost=0.5, max_decisions=3)
    out = [decoder.push(_window(u)) for u in [0, 2, 2, 2, 0, 2, 2, 2, 2]]
    assert {(d.label, d.unit) for d in out} == {("a", 0)}
    # Entering a label from a window of another: the label's unit nearest that window.
    decoder.reset()
    decoder.push(_window(1))
    distances = np.array([0.6, 0.9, 0.3, 1.0])
    strong = Decision("a#2", 2, 1.0, 0.3, np.zeros(2), distances)
    assert decoder.push(strong).unit == 2
    np.testing.assert_array_equal(state_scores(np.array([0.5, 3.0, np.inf])), [-0.25, -4.0, -4.0, -1.0])


@given(
    st.lists(
        st.lists(st.floats(0.0, 2.5, allow_nan=False), min_size=len(_NAMES), max_size=len(_NAMES)),
        min_size=1,
        max_size=120,
    ),
    st.floats(0.05, 5.0),
    st.integers(1, 6),
)
def test_the_evidence_decoder_changes_only_on_evidence_or_at_its_bound(
    rows: list[list[float]], cost: float, most: int
) -> None:
    decoder = EvidenceDecoder(_NAMES, cost, most)
    windows = _windows_of(rows)
    reported = [decoder.push(w) for w in windows]
    labels = ["a", "b", "c"]

    def state(decision: Decision) -> int:
        return 3 if decision.unit < 0 else labels.index(decision.label.split("#")[0])

    for i in range(1, len(windows)):
        before, now, window = state(reported[i - 1]), state(reported[i]), state(windows[i])
        if now == before:
            continue
        evidence = state_scores(windows[i].unit_distances)
        by_label = [max(evidence[0], evidence[2]), evidence[1], evidence[3], evidence[4]]
        # A change is to a state that gained on the reported one, or to the window's own.
        assert by_label[now] > by_label[before] or now == window
    # Never longer than the bound behind max_decisions windows in a row of one state.
    for i in range(most - 1, len(windows)):
        states = {state(w) for w in windows[i - most + 1 : i + 1]}
        if len(states) == 1:
            assert state(reported[i]) == states.pop()


def test_decoder_auto_falls_back_on_the_durations_and_is_not_served(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from primitives.data.synthetic import default_training_set
    from primitives.errors import SettingsError
    from primitives.recognize.recognizer import OnlineRecognizer
    from primitives.training.trainer import TrainerConfig, train
    from primitives.vocab.manifest import RecognizerSettings
    from primitives.vocab.vocabulary import Vocabulary

    motions, ranges = default_training_set()
    vocab = train(motions, ranges, TrainerConfig(behavior_iterations=0), recognizer=RecognizerSettings(decoder="auto"))
    # The synthetic actions last under a second: too short for a hysteresis lag.
    assert vocab.recognizer.decoder == "majority"
    assert vocab.recognizer.decoder_reason.startswith("majority: the units' median")
    assert "auto could not choose" in vocab.recognizer.decoder_reason
    assert Vocabulary.load(vocab.save(tmp_path / "v.vocab")).recognizer == vocab.recognizer
    with pytest.raises(SettingsError, match="decoder 'auto' is chosen when training"):
        OnlineRecognizer(vocab.with_recognizer(RecognizerSettings(decoder="auto")))


@pytest.mark.mocap
def test_decoder_auto_takes_the_best_held_out_candidate() -> None:
    from primitives.data.loading import load_labeled
    from primitives.evaluation.decoder_choice import CANDIDATES
    from primitives.training.trainer import TrainerConfig, train
    from primitives.vocab.manifest import RecognizerSettings
    from tests.conftest import CMU, need

    data = load_labeled(need(CMU) / "segments.csv")
    keep = [i for i, r in enumerate(data.rows) if not r.group.endswith("14_14.amc")]
    training = data.subset(keep)
    vocab = train(
        training.motions,
        training.ranges,
        TrainerConfig(units="labels", behavior_iterations=0),
        recognizer=RecognizerSettings(decoder="auto", recognize_neighbors=2),
    )
    reason = vocab.recognizer.decoder_reason
    assert "over 3 held-out folds" in reason and vocab.recognizer.recognize_neighbors == 2  # other fields kept
    scores = {name: float(reason.split(f"{name} ")[-1].split(",")[0].rstrip(")")) for name in CANDIDATES}
    chosen = reason.split(" (auto")[0]
    assert scores[chosen] == max(scores.values())
    settings = CANDIDATES[chosen]
    assert (vocab.recognizer.decoder, vocab.recognizer.min_decisions) == (settings.decoder, settings.min_decisions)


def test_the_segments_decoder_revises_a_flicker_that_later_evidence_outweighs() -> None:
    # One window of b gains 0.75 > 0.5 on a: reported at once; the three windows of a after it
    # outweigh it, so the best path never left a and the tail revises the b decision.
    decoder = EvidenceDecoder(_NAMES, switch_cost=0.5, max_decisions=None, lag=5)
    out = [decoder.push(_window(u)).label for u in [0] * 5 + [1] + [0] * 3]
    assert out == ["a"] * 5 + ["b"] + ["a"] * 3
    assert decoder.tail() == ["a"] * 6  # the lag's 5 decisions and the newest
    assert decoder.max_lag_decisions == 5
    # A change that holds is kept, and placed where its evidence began.
    out = [decoder.push(_window(3)).label for _ in range(3)]
    assert out == ["c"] * 3 and decoder.tail() == ["a"] * 3 + ["c"] * 3
    decoder.reset()
    assert decoder.tail() == []
    with pytest.raises(ValueError, match="lag must be >= 0"):
        EvidenceDecoder(_NAMES, 1.0, None, -1)


def _viterbi_paths(windows: list[Decision], cost: float) -> list[list[int]]:
    """After each window, the best path (states by decision) ending in the highest-scored state,
    by plain Viterbi over the whole history; ties to staying."""
    labels = ["a", "b", "c"]
    of_unit = [labels.index(n.split("#")[0]) for n in _NAMES]
    paths: list[list[int]] = []
    scores: np.ndarray | None = None
    history: list[list[int]] = []
    for w in windows:
        by_unit = state_scores(w.unit_distances)
        e = np.full(4, -np.inf)
        for u, s in enumerate(of_unit):
            e[s] = max(e[s], by_unit[u])
        e[3] = by_unit[-1]
        if scores is None:
            history, scores = [[s] for s in range(4)], e - e.max()
        else:
            best = int(np.argmax(scores))
            enter = scores[best] - cost
            history = [history[s] + [s] if scores[s] >= enter else history[best] + [s] for s in range(4)]
            scores = np.maximum(scores, enter) + e
            scores -= scores.max()
        paths.append(history[int(np.argmax(scores))])
    return paths


@given(
    st.lists(
        st.lists(st.floats(0.0, 2.5, allow_nan=False), min_size=len(_NAMES), max_size=len(_NAMES)),
        min_size=1,
        max_size=80,
    ),
    st.floats(0.05, 5.0),
    st.integers(1, 8),
)
def test_the_segments_decoders_tail_is_the_newest_part_of_the_best_path(
    rows: list[list[float]], cost: float, lag: int
) -> None:
    decoder = EvidenceDecoder(_NAMES, cost, None, lag)
    windows = _windows_of(rows)
    names = ["a", "b", "c", "unknown"]
    for window, path in zip(windows, _viterbi_paths(windows, cost), strict=True):
        reported = decoder.push(window)
        tail = decoder.tail()
        assert len(tail) == min(lag + 1, len(path))
        assert tail[-1] == reported.label.split("#")[0]
        # Where the reported state is the best one, the tail is the best path's end.
        if tail[-1] == names[path[-1]]:
            assert tail == [names[s] for s in path[-len(tail) :]]


def test_the_decoders_novelty_sums_the_evidence_for_unseen_motion() -> None:
    decoder = EvidenceDecoder(_NAMES, switch_cost=1.0, max_decisions=None, lag=3)
    assert np.isnan(decoder.novelty)
    decoder.push(_window(0))
    assert decoder.novelty == pytest.approx(-1.0 + 0.25)  # unknown's -1 against a's -0.25
    # Windows far from every unit: each adds 4 - 1 = 3 for unknown, until the path is there.
    leads = []
    for _ in range(3):
        decoder.push(_window(-1, far=3.0))
        leads.append(decoder.novelty)
    assert leads[0] > 0 and leads == sorted(leads) and decoder.tail()[-1] == "unknown"


def test_the_evidence_decoders_unknown_follows_the_vocabularys_novelty_rule() -> None:
    # Near unit a by distance (known by the distance rule) but novel by the rule's ratio, and
    # far from every unit (unknown by distance) but clearly nearest b by the rule.
    def window(unit: int, distances: list[float], ratio: float | None) -> Decision:
        label = _NAMES[unit] if unit >= 0 else "unknown"
        return Decision(label, unit, 1.0, min(distances), np.zeros(2), np.array(distances), ratio)

    for lag in (0, 5):
        decoder = EvidenceDecoder(_NAMES, switch_cost=1.0, max_decisions=None, lag=lag)
        near = [0.5, 0.6, 0.6, 0.6]
        assert [decoder.push(window(0, near, None)).label for _ in range(4)] == ["a"] * 4
        reported = [decoder.push(window(-1, near, 1.6)).label for _ in range(6)]
        assert reported[-1] == "unknown", reported
        far = [1.9, 1.5, 1.9, 1.9]
        reported = [decoder.push(window(1, far, 0.6)).label for _ in range(6)]
        assert reported[-1] == "b", reported
        # By the distance alone the same far windows are unknown.
        alone = [decoder.push(window(-1, far, None)).label for _ in range(6)]
        assert alone[-1] == "unknown", alone
