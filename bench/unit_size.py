"""The smallest unit's share of the training points, chosen by nested leave-one-actor-out CV.

Sweep-and-prune makes a unit of every core group holding at least ``cluster_min_share`` of
the points; smaller groups join the unit of their nearest core point. On HDM05 the default
(1/50) let the unit count grow with the clips (``bench/unit_growth.py``). Candidates: 0.02,
0.03, 0.04, 0.06.

Outer folds: each training actor of ``train_all.csv`` held out in turn (bd, bk, dg; 189 clips),
and the customary split (train ``train.csv``, test ``test.csv``: the test actors were looked at
before, so that row is labelled). Inside each outer training set, leave one actor out; the
criterion, fixed beforehand, is the inner folds' mean accuracy (ties: the smaller share).
Reported per outer fold: the inner scores, the chosen share, and for every candidate the outer
accuracy, unit count and ARI (only the chosen one's is the fold's figure).

    python bench/unit_size.py [--json]
"""

from __future__ import annotations

from bench import harness
from bench.common import hdm05_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.evaluation.choice import choose  # noqa: E402
from primitives.evaluation.contract import evaluate_vocabulary, unit_agreement  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402

SHARES = [0.02, 0.03, 0.04, 0.06]


def fit_and_score(train_data: LabeledData, test_data: LabeledData, share: float) -> dict[str, float]:
    vocab = train(train_data.motions, train_data.ranges, TrainerConfig(cluster_min_share=share))
    scored = evaluate_vocabulary(vocab, test_data)
    return {"accuracy": scored["accuracy"], "n_units": vocab.n_units, "ari": unit_agreement(vocab)["ari"]}


def choose_share(train_data: LabeledData) -> tuple[float, dict[float, float]]:
    """The share with the best mean accuracy over leave-one-actor-out folds of ``train_data``; ties
    to the smaller share, by the one rule of :func:`~primitives.evaluation.choice.choose`."""
    per_fold = {
        str(share): [fit_and_score(*train_data.split(g), share)["accuracy"] for g in train_data.groups]
        for share in SHARES
    }
    choice = choose(per_fold, {str(share): share for share in SHARES})
    return float(choice.chosen), {share: choice.means[str(share)] for share in SHARES}


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    args = harness.parse(parser)
    need(hdm05_dir())
    everything = load_labeled(hdm05_dir() / "train_all.csv", group_by="actor")
    outer = [(f"hold out {g}", *everything.split(g)) for g in everything.groups]
    outer.append(
        (
            "customary (test looked at before)",
            load_labeled(hdm05_dir() / "train.csv", group_by="actor"),
            load_labeled(hdm05_dir() / "test.csv"),
        )
    )
    folds: list[dict[str, object]] = []
    outer_scores: list[dict[float, dict[str, float]]] = []
    chosen_shares: list[float] = []
    for name, train_data, test_data in outer:
        chosen, inner = choose_share(train_data)
        every = {share: fit_and_score(train_data, test_data, share) for share in SHARES}
        folds.append({"fold": name, "inner": inner, "chosen": chosen, "outer": every})
        outer_scores.append(every)
        chosen_shares.append(chosen)
        inner_text = ", ".join(f"{s:g}: {v:.3f}" for s, v in inner.items())
        print(f"{name}: inner accuracy {inner_text} -> {chosen:g}", flush=True)
        for share, row in every.items():
            mark = "  <- chosen" if share == chosen else ""
            print(
                f"    {share:g}: outer accuracy {row['accuracy']:.3f}, {row['n_units']:.0f} units, "
                f"ARI {row['ari']:.3f}{mark}",
                flush=True,
            )
    # The actors' folds (the last fold is the customary split).
    mean = {share: float(np.mean([scores[share]["accuracy"] for scores in outer_scores[:-1]])) for share in SHARES}
    nested = float(
        np.mean([scores[c]["accuracy"] for scores, c in zip(outer_scores[:-1], chosen_shares, strict=False)])
    )
    print(f"leave one actor out, outer mean accuracy with the inner choice: {nested:.3f}")
    harness.finish(args, {"folds": folds, "nested_mean_accuracy": nested, "mean_accuracy_by_share": mean})


if __name__ == "__main__":
    main()
