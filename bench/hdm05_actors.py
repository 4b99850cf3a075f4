"""HDM05 leave one actor out over all five actors, the project beside 1-NN peers on the same folds.

The shared clips hold five actors: bd, bk and dg (``train_all.csv``, 189 clips) and mm and tr
(``test.csv``, 38 clips). Each actor is held out in turn and the rest trained on, with the actors
as groups (so the unknown threshold is calibrated across actors); the customary split (train
``train.csv``, test ``test.csv``) is the last row, as in ``bench/groups.py``. Side by side on
the same folds: a 1-NN on time-normalized rotation features (16 frames of the project's per-frame
features) and a 1-NN on the project's own reduced descriptors. Both 1-NNs always name a class;
the project may say ``unknown``, and its ``false_unknown_rate`` is the share of test clips (all
of known classes) it called so. No setting is chosen here: every figure is an outer-fold one
with the defaults. The test actors mm/tr were looked at before (the customary split).

    python bench/hdm05_actors.py [--json]
"""

from __future__ import annotations

import csv
import tempfile
import time
from pathlib import Path

from bench import harness
from bench.common import hdm05_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from bench.peers import RawNN, time_normalized  # noqa: E402
from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.recognize.recognizer import classify_segment  # noqa: E402
from primitives.represent.descriptors import segment_descriptor  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary, base_label  # noqa: E402


def all_actors(folder: Path) -> Path:
    """One labels CSV of the five actors' clips, with absolute paths and the ``actor`` column."""
    path = folder / "hdm05_five_actors.csv"
    with path.open("w", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(["file", "label", "actor"])
        for name in ("train_all.csv", "test.csv"):
            with (hdm05_dir() / name).open(encoding="utf-8") as handle:
                for row in csv.DictReader(handle):
                    writer.writerow([hdm05_dir() / row["file"], row["label"], row["actor"]])
    return path


def clips(data: LabeledData) -> tuple[list[np.ndarray], np.ndarray]:
    """Every range's frames and its label."""
    frames, labels = [], []
    for r in data.ranges:
        m = data.motions[r.motion]
        frames.append(m.values[(r.start or 0) : (r.stop or m.n_frames)])
        labels.append(str(r.label))
    return frames, np.array(labels)


def peer_inputs(vocab: Vocabulary, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A clip's per-frame features (all substructures) and its reduced descriptor, from one evaluation."""
    feats = vocab.frame_features(values)
    spec = vocab.descriptor
    reduced = [
        s.reduce(segment_descriptor(f, spec)[None, :])[0] for s, f in zip(vocab.substructures, feats, strict=True)
    ]
    return np.hstack(feats), np.hstack(reduced)


def fold(train_data: LabeledData, test_data: LabeledData) -> dict[str, float]:
    """The project and the two 1-NNs on one split."""
    t0 = time.perf_counter()
    vocab = train(train_data.motions, train_data.ranges)
    fit = time.perf_counter() - t0
    train_clips, y_train = clips(train_data)
    test_clips, y_test = clips(test_data)
    predicted = np.array([base_label(classify_segment(vocab, v).label) for v in test_clips])
    known = np.isin(y_test, vocab.manifest.labels)

    (feats_train, desc_train), (feats_test, desc_test) = (
        zip(*[peer_inputs(vocab, v) for v in clips_], strict=True) for clips_ in (train_clips, test_clips)
    )
    rotation = RawNN().fit(time_normalized(list(feats_train)), y_train)
    by_rotation = rotation.predict(time_normalized(list(feats_test)))
    descriptors = RawNN().fit(np.array(desc_train), y_train)
    by_descriptor = descriptors.predict(np.array(desc_test))
    return {
        "n_train": len(train_clips),
        "n_test": len(test_clips),
        "accuracy": float(np.mean(predicted == y_test)),
        "false_unknown_rate": float(np.mean(predicted[known] == UNKNOWN)) if known.any() else float("nan"),
        "rotation_1nn_accuracy": float(np.mean(by_rotation == y_test)),
        "descriptor_1nn_accuracy": float(np.mean(by_descriptor == y_test)),
        "n_units": vocab.n_units,
        "fit_s": fit,
    }


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    args = harness.parse(parser)
    need(hdm05_dir())
    t0 = time.perf_counter()
    everything = load_labeled(all_actors(Path(tempfile.mkdtemp(prefix="hdm05-actors-"))), group_by="actor")
    splits = [(f"hold out {g}", *everything.split(g)) for g in everything.groups]
    customary = load_labeled(hdm05_dir() / "train.csv", group_by="actor"), load_labeled(hdm05_dir() / "test.csv")
    splits.append(("customary: test mm/tr", *customary))
    print("| fold | clips train / test | project: accuracy | false unknown | rotation 1-NN | descriptor 1-NN |")
    print("| --- | --- | --- | --- | --- | --- |")
    folds: list[dict[str, object]] = []
    held_out: list[dict[str, float]] = []
    for name, train_data, test_data in splits:
        r = fold(train_data, test_data)
        folds.append({"fold": name, **r})
        if name.startswith("hold out"):
            held_out.append(r)
        print(
            f"| {name} | {r['n_train']} / {r['n_test']} | {r['accuracy']:.3f} | {r['false_unknown_rate']:.3f} | "
            f"{r['rotation_1nn_accuracy']:.3f} | {r['descriptor_1nn_accuracy']:.3f} |",
            flush=True,
        )
    keys = ("accuracy", "false_unknown_rate", "rotation_1nn_accuracy", "descriptor_1nn_accuracy")
    mean = {k: float(np.mean([f[k] for f in held_out])) for k in keys}
    print(
        f"| mean of the five held-out actors | - | {mean['accuracy']:.3f} | {mean['false_unknown_rate']:.3f} | "
        f"{mean['rotation_1nn_accuracy']:.3f} | {mean['descriptor_1nn_accuracy']:.3f} |"
    )
    seconds = time.perf_counter() - t0
    print(f"{seconds:.0f} s")
    harness.finish(args, {"folds": folds, "mean": mean, "seconds": seconds})


if __name__ == "__main__":
    main()
