"""Calibrating the unknown threshold across groups: HDM05 actors, side by side with per-file calibration.

Leave one actor out over the training actors' 189 clips (``train_all.csv``, actors bd/bk/dg),
and the customary split (train bd/bk/dg, test mm/tr; the test actors were looked at only here,
no setting is chosen on them). For each fold the same training data is trained twice: with
every file its own group (the unknown threshold from distances to other takes, the default
without a group column) and with the actors as groups (distances to other actors). Reported
per fold: accuracy, and ``false_unknown_rate``, the share of test clips of known classes
called ``unknown``.

    python bench/groups.py [--json]
"""

from __future__ import annotations

from dataclasses import replace

from bench import harness
from bench.common import hdm05_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.recognize.recognizer import classify_segment  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.vocabulary import UNKNOWN, base_label  # noqa: E402


def ungrouped(data: LabeledData) -> LabeledData:
    """The same data with every file its own group."""
    return LabeledData(data.motions, [replace(r, group=None) for r in data.ranges], data.rows)


def score(train_data: LabeledData, test_data: LabeledData) -> dict[str, float]:
    vocab = train(train_data.motions, train_data.ranges)
    truth, predicted = [], []
    for r in test_data.ranges:
        m = test_data.motions[r.motion]
        decision = classify_segment(vocab, m.values[(r.start or 0) : (r.stop or m.n_frames)])
        truth.append(str(r.label))
        predicted.append(base_label(decision.label))
    t, p = np.array(truth), np.array(predicted)
    known = np.isin(t, vocab.manifest.labels)
    return {
        "accuracy": float(np.mean(t == p)),
        "false_unknown_rate": float(np.mean(p[known] == UNKNOWN)) if known.any() else float("nan"),
        "unknown_distance": vocab.manifest.unknown_distance,
    }


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    args = harness.parse(parser)
    need(hdm05_dir())
    folds = []
    everything = load_labeled(hdm05_dir() / "train_all.csv", group_by="actor")
    splits = [(f"hold out {g}", *everything.split(g)) for g in everything.groups]
    customary = load_labeled(hdm05_dir() / "train.csv", group_by="actor"), load_labeled(hdm05_dir() / "test.csv")
    splits.append(("customary: test mm/tr", *customary))
    for name, train_data, test_data in splits:
        a, b = score(ungrouped(train_data), test_data), score(train_data, test_data)
        folds.append({"fold": name, "per_file": a, "per_actor": b})
        print(
            f"{name:<24} per file: accuracy {a['accuracy']:.3f}, false unknown {a['false_unknown_rate']:.3f} | "
            f"per actor: accuracy {b['accuracy']:.3f}, false unknown {b['false_unknown_rate']:.3f}",
            flush=True,
        )
    harness.finish(args, {"folds": folds})


if __name__ == "__main__":
    main()
