"""What another performer's posture offsets cost on the CMU exercises, and what removing them gives.

The CMU exercises hold two subjects: trials 13_29, 13_30 and 13_31 of subject 13, and 14_14 of
subject 14. Leave one trial out, the other subject's trial is the one every method does worst on.
This bench prints

1. which joint-angle channels differ most between the two subjects doing the same exercise (the
   difference of the exercise's mean angle, in units of its spread within a trial);
2. leave one trial out, streamed: the project (``evaluate --stream`` figures) and the 1-NN on the
   project's own descriptors (Table 2's raw 1-NN), on the motions as recorded and on motions
   with chosen channels normalized per performer. A channel set is either centered by the
   performer's running mean so far (causal: what a live service could do) or held constant
   (the channels dropped, as far as any distance sees);
3. leave one trial and one class out (Table 2b's nine runs), the project's unknown AUROC,
   recall and false unknown rate, as recorded and with the elbows centered.

The channel sets are fixed in this file; the elbow set was found by looking at these folds, so
no figure here is a generalization figure. Vocabularies are trained without behaviors (they take
no part in recognition). One BLAS thread.

``python bench/performer_offsets.py [--json]`` (about 5 minutes on this project's 2-core machine).
"""

from __future__ import annotations

import dataclasses
import functools
import sys
import time
from collections.abc import Callable
from pathlib import Path

from bench import harness
from bench.common import cmu_class_folds, cmu_dir, cmu_folds, figure, frame_labels, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from bench.peers import RawNN  # noqa: E402
from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.data.motion import Motion  # noqa: E402
from primitives.evaluation.contract import evaluate_vocabulary  # noqa: E402
from primitives.evaluation.report import VocabularyScores  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary  # noqa: E402

#: The other subject's trial.
OTHER = "14_14"
#: Elbow flexion (CMU's radius bones have one channel, rx).
ELBOWS = ("rradius rx", "lradius rx")
#: The forearm: elbow flexion and wrist rotation.
FOREARMS = (*ELBOWS, "rwrist ry", "lwrist ry")
#: Every variant: a name, its channels (None: every channel but the root's) and what is done to them.
VARIANTS: tuple[tuple[str, tuple[str, ...] | None, str], ...] = (
    ("as recorded", (), "none"),
    ("elbows centered", ELBOWS, "center"),
    ("forearms held constant", FOREARMS, "hold"),
    ("all joints centered", None, "center"),
)
#: Part 3's variants, and the classes held out there (Table 2b's).
UNKNOWN_VARIANTS = VARIANTS[:2]
HELD_OUT = ["ArmCircle", "Jog", "Squat"]
#: The open-set figures part 3 reports.
OPEN_SET = ("unknown_auroc", "unknown_recall", "false_unknown_rate")


def running_mean(values: np.ndarray) -> np.ndarray:
    """Each frame's mean over the frames so far (causal), per column."""
    return np.cumsum(values, axis=0) / np.arange(1, len(values) + 1)[:, None]


def normalized(motion: Motion, channels: tuple[str, ...] | None, how: str) -> Motion:
    """``motion`` with ``channels`` centered by their running mean or held at 0 (``how``)."""
    if how == "none":
        return motion
    names = [c for c in motion.channels if not c.startswith("root")] if channels is None else list(channels)
    cols = [motion.channels.index(c) for c in names]
    values = np.array(motion.values, dtype=np.float64)
    block = values[:, cols]
    values[:, cols] = block - running_mean(block) if how == "center" else 0.0
    return dataclasses.replace(motion, values=values)


def transformed(data: LabeledData, change: Callable[[Motion], Motion]) -> LabeledData:
    return dataclasses.replace(data, motions=[change(m) for m in data.motions])


@dataclasses.dataclass(frozen=True)
class ChannelOffset:
    """How far one channel's mean lies from the other subject's, in degrees and in spreads."""

    channel: str
    degrees: float
    spreads: float


@dataclasses.dataclass(frozen=True)
class ExerciseOffsets:
    """The channels that differ most between the subjects on one exercise, largest first."""

    exercise: str
    channels: list[ChannelOffset]


def subject_offsets(top: int = 8) -> list[ExerciseOffsets]:
    """Per exercise that both subjects perform: the channels whose mean differs most between them."""
    data = load_labeled(need(cmu_dir()) / "segments.csv")
    by_label: dict[str, dict[bool, list[np.ndarray]]] = {}
    spread: dict[str, list[np.ndarray]] = {}
    for r, row in zip(data.ranges, data.rows, strict=True):
        if r.label is None:
            continue
        values = data.motions[r.motion].values[r.start : r.stop]
        other = row.path.stem == OTHER
        by_label.setdefault(r.label, {}).setdefault(other, []).append(values.mean(axis=0))
        spread.setdefault(r.label, []).append(values.std(axis=0))
    channels = data.motions[0].channels
    rows = []
    for label, sides in by_label.items():
        if len(sides) < 2:
            continue
        diff = sides[True][0] - np.mean(sides[False], axis=0)
        z = diff / (np.mean(spread[label], axis=0) + 1e-3)
        order = [i for i in np.argsort(-np.abs(z)) if not channels[i].startswith("root t")][:top]
        rows.append(ExerciseOffsets(label, [ChannelOffset(channels[i], float(diff[i]), float(z[i])) for i in order]))
    return rows


def trained(
    tr_csv: Path, te_csv: Path, change: Callable[[Motion], Motion]
) -> tuple[Vocabulary, LabeledData, VocabularyScores]:
    """A vocabulary of the changed training motions, the changed test set and its streamed scores."""
    data = transformed(load_labeled(tr_csv), change)
    test = transformed(load_labeled(te_csv), change)
    vocab = train(data.motions, data.ranges, TrainerConfig(behavior_iterations=0))
    return vocab, test, evaluate_vocabulary(vocab, test, stream=True)


def fold_scores(tr_csv: Path, te_csv: Path, change: Callable[[Motion], Motion]) -> dict[str, float]:
    """The project's streamed accuracy_known and false_unknown_rate, and the raw 1-NN's accuracy."""
    vocab, test, scores = trained(tr_csv, te_csv, change)
    names = vocab.manifest.labels
    labelled = vocab.points.labels >= 0
    nn = RawNN().fit(vocab.runtime.training.points[labelled], np.array(names)[vocab.points.labels[labelled]])
    motion, truth = test.motions[0], frame_labels(test)
    every, length = 12, vocab.manifest.window_frames
    ends = np.arange(0, motion.n_frames, every)
    decided = nn.predict(np.hstack(vocab.window_points(vocab.frame_features(motion.values), ends, length)))
    predicted = np.repeat(decided, every)[: motion.n_frames]
    known = np.isin(truth, names)
    return {
        "project_accuracy_known": figure(scores, "accuracy_known"),
        "project_false_unknown_rate": figure(scores, "false_unknown_rate"),
        "raw_1nn_accuracy_known": float(np.mean(predicted[known] == truth[known])),
    }


def unknown_scores(tr_csv: Path, te_csv: Path, change: Callable[[Motion], Motion]) -> dict[str, float]:
    """The project's open-set figures on a test trial that holds a class training lacks."""
    scores = trained(tr_csv, te_csv, change)[2]
    return {key: figure(scores, key) for key in OPEN_SET}


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    args = harness.parse(parser)
    t0 = time.perf_counter()
    offsets = subject_offsets()
    print(f"Channels whose mean differs most between subject 14 ({OTHER}) and subject 13, per exercise")
    print("(degrees; in brackets, in units of the exercise's spread within a trial):")
    for row in offsets:
        cells = ", ".join(f"{c.channel} {c.degrees:+.0f} ({c.spreads:+.1f})" for c in row.channels)
        print(f"- {row.exercise}: {cells}")
    folds = cmu_folds()
    trials = [trial for trial, _, _ in folds]
    print("\nLeave one trial out, streamed; accuracy_known per held-out trial (project false_unknown_rate)")
    print(f"| channels | method | {' | '.join(trials)} | mean |")
    print("| --- | --- |" + " --- |" * (len(trials) + 1))
    variants = []
    for name, channels, how in VARIANTS:
        per_fold = [
            fold_scores(tr, te, functools.partial(normalized, channels=channels, how=how)) for _, tr, te in folds
        ]
        variant: dict[str, object] = {
            "variant": name,
            "channels": ["every joint"] if channels is None else list(channels),
            "how": how,
        }
        for key in per_fold[0]:
            variant[key] = [f[key] for f in per_fold]
        variants.append(variant)
        project = " | ".join(
            f"{f['project_accuracy_known']:.3f} ({f['project_false_unknown_rate']:.3f})" for f in per_fold
        )
        mean = np.mean([f["project_accuracy_known"] for f in per_fold])
        print(f"| {name} | project | {project} | {mean:.3f} |")
        raw = " | ".join(f"{f['raw_1nn_accuracy_known']:.3f}" for f in per_fold)
        print(f"| {name} | raw 1-NN | {raw} | {np.mean([f['raw_1nn_accuracy_known'] for f in per_fold]):.3f} |")
        print(f"  {name} done", file=sys.stderr, flush=True)
    print(f"\nLeave one trial and one class out ({', '.join(HELD_OUT)}), streamed; the project, mean over the runs")
    print("| channels | unknown_auroc (min-max) | unknown_recall | false_unknown_rate |")
    print("| --- | --- | --- | --- |")
    unknown = []
    runs = cmu_class_folds(HELD_OUT)
    for name, channels, how in UNKNOWN_VARIANTS:
        change = functools.partial(normalized, channels=channels, how=how)
        per_run = [unknown_scores(tr, te, change) for _, _, tr, te in runs]
        auroc = [r["unknown_auroc"] for r in per_run]
        means = {key: float(np.mean([r[key] for r in per_run])) for key in OPEN_SET}
        unknown.append(
            {"variant": name, "runs": [f"{c}/{t}" for c, t, _, _ in runs], "per_run": per_run, "mean": means}
        )
        print(
            f"| {name} | {means['unknown_auroc']:.3f} ({min(auroc):.3f}-{max(auroc):.3f}) | "
            f"{means['unknown_recall']:.3f} | {means['false_unknown_rate']:.3f} |"
        )
        print(f"  {name}, unknown runs done", file=sys.stderr, flush=True)
    seconds = time.perf_counter() - t0
    print(f"\n{seconds:.0f} s")
    harness.finish(
        args,
        {
            "offsets": [dataclasses.asdict(o) for o in offsets],
            "trials": trials,
            "variants": variants,
            "unknown": unknown,
            "seconds": seconds,
        },
    )


if __name__ == "__main__":
    main()
