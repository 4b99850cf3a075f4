"""Choose the stream decoder by nested cross-validation over the CMU training trials.

Candidates: those of ``--decoder auto`` (``primitives.evaluation.decoder_choice.CANDIDATES``):
the majority filter (the default), the hysteresis decoder with M = 2, 3, 5, 8, 12, the
duration decoder (a change to a unit needs 0.1, 0.25 or 0.5 of the unit's median training
run, at most 8 decisions; to ``unknown``, 3), the evidence decoder (online Viterbi over the
labels, a change costing 1, 2 or 4 squared distances over ``unknown_distance``, at most 8
decisions) and the segments decoder (the same without a forced change, revising its last
0.7 s; costs 1, 2, 4). Each candidate's figures include the segmentation as the action events
place it (``*_by_onset``; with ``segments``, as revised).
For each held-out trial, every candidate is scored by leave-one-trial-out over the three
remaining (training) trials only, and the best is then scored once on the held-out trial. The
criterion, fixed before any run: the mean of ``accuracy_known`` and ``edit_score`` (frame
accuracy and the order of the recognized actions count alike). The decoder does not change
training, so each fold trains once and decodes with every candidate.

A second choice is made the same way with ``accuracy_known_by_onset`` in place of
``accuracy_known`` (the frames as the service's action events place them, starting at the
decoder's onset). That criterion was defined after the by-onset figures of three fixed
settings had been seen on the outer folds (README), so its held-out figures carry that caveat.
A third (``chosen_by_events``) takes both from the frames as the events place them
(``accuracy_known_by_onset`` and ``edit_score_by_onset``), the criterion ``--decoder auto``
uses (``primitives.evaluation.decoder_choice.CRITERION``); it was defined after the held-out
figures of ``--decoder auto`` with the segments candidates had been seen, with the same caveat.

``--clustering`` derives the action units another way (``TrainerConfig.clustering``), so the
choice can be made again for those units.

    python bench/decoders.py [--clustering ward] [--json]
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

from bench import harness
from bench.common import add_clustering_option, cmu_dir, need, nested_splits, single_thread

single_thread()

from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.evaluation.choice import choose  # noqa: E402
from primitives.evaluation.contract import evaluate_vocabulary  # noqa: E402
from primitives.evaluation.decoder_choice import CANDIDATES  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402

KEYS = (
    "accuracy_known",
    "accuracy_known_by_onset",
    "edit_score",
    "edit_score_by_onset",
    "f1_at_50",
    "f1_at_50_by_onset",
    "n_runs",
    "n_runs_by_onset",
    "n_true_segments",
    "false_unknown_rate",
    "decoder_lag_s",
)


def criterion(result: dict[str, object], keys: tuple[str, str] = ("accuracy_known", "edit_score")) -> float:
    """The mean of an accuracy and an edit score (``keys``: accuracy_known or
    accuracy_known_by_onset, edit_score or edit_score_by_onset)."""
    return (float(result[keys[0]]) + float(result[keys[1]])) / 2  # type: ignore[arg-type]


CRITERIA = {
    "chosen": ("accuracy_known", "edit_score"),
    "chosen_by_onset": ("accuracy_known_by_onset", "edit_score"),
    "chosen_by_events": ("accuracy_known_by_onset", "edit_score_by_onset"),
}


def scores(
    train_data: LabeledData, test_data: LabeledData, config: TrainerConfig | None = None
) -> dict[str, dict[str, object]]:
    """Every candidate's stream figures on ``test_data``, from one vocabulary of ``train_data``."""
    vocab = train(train_data.motions, train_data.ranges, config)
    out = {}
    for name, settings in CANDIDATES.items():
        result = evaluate_vocabulary(vocab.with_recognizer(settings), test_data, stream=True)
        figures: Mapping[str, object] = result
        out[name] = {k: figures[k] for k in KEYS}
    return out


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    add_clustering_option(parser)
    args = harness.parse(parser)
    config = TrainerConfig(clustering=args.clustering)
    data = load_labeled(need(cmu_dir()) / "segments.csv")
    t0 = time.perf_counter()
    report = []
    for held_out, outer_train, outer_test, inner_splits in nested_splits(data):
        inner: dict[str, dict[str, list[float]]] = {key: {name: [] for name in CANDIDATES} for key in CRITERIA}
        for inner_train, inner_test in inner_splits:
            for name, result in scores(inner_train, inner_test, config).items():
                for key, keys in CRITERIA.items():
                    inner[key][name].append(criterion(result, keys))
        outer = scores(outer_train, outer_test, config)
        fold: dict[str, object] = {"held_out": Path(held_out).stem, "outer": outer}
        for key in CRITERIA:
            choice = choose(inner[key])  # the best inner mean, ties to the first listed
            means, chosen = choice.means, choice.chosen
            fold[key] = chosen
            fold["inner" if key == "chosen" else f"inner_{key.removeprefix('chosen_')}"] = means
            shown = ", ".join(f"{k} {v:.3f}" for k, v in means.items())
            print(
                f"{Path(held_out).stem} [{' + '.join(CRITERIA[key])}]: inner {shown}"
                f" -> {chosen}; held-out {chosen}: " + ", ".join(f"{k} {outer[chosen][k]}" for k in KEYS[:5]),
                flush=True,
            )
        report.append(fold)
    print(f"{time.perf_counter() - t0:.0f} s")
    harness.finish(args, {"folds": report, "seconds": time.perf_counter() - t0, "clustering": args.clustering})


if __name__ == "__main__":
    main()
