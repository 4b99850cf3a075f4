"""Joint rotations against joint positions for new performers: a plain 1-NN on each, same folds.

The representation question of recognizing performers the vocabulary never saw, asked of the
project's own forward kinematics (:mod:`primitives.kinematics`). Features per frame:

- ``rotations``: the project's per-bone rotation features (:func:`~primitives.represent.features.frame_features`);
- ``positions``: every bone's end point in the heading-free body frame, on the canonical skeleton
  (one skeleton for every performer), in leg lengths;
- ``positions, own skeleton``: the same on each HDM05 actor's own ASF (HDM05 only);
- ``positions + velocity``: the canonical positions and their change over 0.1 s (CMU only).

Two protocols, no setting chosen on them (the descriptors are fixed beforehand: the issue's):

1. HDM05 leave one actor out over ``train_all.csv`` (actors bd, bk, dg, 189 clips): each clip
   resampled to 16 frames, flattened, plus each feature's spread over the clip; 1-NN.
2. CMU leave one trial out, streamed: a causal window of 0.5 s ending every 12th frame,
   resampled to 8 frames, plus its spread; 1-NN on the other trials' windows (labelled at their
   last frame); each decision labels its 12 frames; accuracy over the labelled frames.

    python bench/pose_features.py [--json]
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable
from pathlib import Path

from bench import harness
from bench.common import cmu_dir, hdm05_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from bench.peers import RawNN  # noqa: E402
from primitives.data.io.asf_amc import read_amc  # noqa: E402
from primitives.data.loading import load_labeled  # noqa: E402
from primitives.data.motion import Motion  # noqa: E402
from primitives.kinematics import CANONICAL, BoneTree, body_frame, bone_ends, read_bone_tree  # noqa: E402
from primitives.represent.features import frame_features  # noqa: E402
from primitives.segment.resampling import resample  # noqa: E402

Features = Callable[[Motion, str], np.ndarray]


def rotations(motion: Motion, actor: str = "") -> np.ndarray:
    return frame_features(motion)


def positions(tree: BoneTree | None = None) -> Features:
    """Canonical (``tree`` None) or own-skeleton positions, flattened per frame."""
    trees: dict[str, BoneTree] = {}

    def features(motion: Motion, actor: str) -> np.ndarray:
        if tree is not None:
            skeleton = tree
        else:
            skeleton = trees.setdefault(actor, read_bone_tree(hdm05_dir() / "asf" / f"HDM_{actor}.asf"))
        ends, root, rotation = bone_ends(skeleton, motion)
        return body_frame(ends, root, rotation, skeleton.leg_length()).reshape(motion.n_frames, -1)

    return features


def with_velocity(base: Features, fps: float, seconds: float = 0.1) -> Features:
    def features(motion: Motion, actor: str) -> np.ndarray:
        x = base(motion, actor)
        lag = max(1, round(seconds * fps))
        change = np.vstack([np.zeros((lag, x.shape[1])), x[lag:] - x[:-lag]])
        return np.hstack([x, change])

    return features


def _descriptor(frames: np.ndarray, samples: int) -> np.ndarray:
    return np.concatenate([resample(frames, samples).ravel(), frames.std(axis=0)])


def hdm05(methods: dict[str, Features]) -> dict[str, dict[str, float]]:
    """Leave one actor out over the training actors' 189 clips: accuracy per held-out actor."""
    folder = need(hdm05_dir())
    with (folder / "train_all.csv").open(encoding="latin-1") as handle:
        rows = list(csv.DictReader(handle))
    actors = [r["actor"] for r in rows]
    labels = np.array([r["label"] for r in rows])
    motions = [read_amc(folder / r["file"]) for r in rows]
    out: dict[str, dict[str, float]] = {}
    for name, features in methods.items():
        x = np.array([_descriptor(features(m, a), 16) for m, a in zip(motions, actors, strict=True)])
        scores = {}
        for held in sorted(set(actors)):
            test = np.array([a == held for a in actors])
            predicted = RawNN().fit(x[~test], labels[~test]).predict(x[test])
            scores[held] = float(np.mean(predicted == labels[test]))
        scores["mean"] = float(np.mean(list(scores.values())))
        out[name] = scores
        print(f"HDM05 leave one actor out, {name}: " + ", ".join(f"{k} {v:.3f}" for k, v in scores.items()), flush=True)
    return out


def _windows(x: np.ndarray, length: int, hop: int) -> tuple[np.ndarray, np.ndarray]:
    ends = np.arange(length - 1, len(x), hop)
    return np.array([_descriptor(x[e - length + 1 : e + 1], 8) for e in ends]), ends


def cmu(methods: dict[str, Features]) -> dict[str, dict[str, float]]:
    """Leave one trial out, streamed: accuracy over each held-out trial's labelled frames."""
    data = load_labeled(need(cmu_dir()) / "segments.csv")
    truth = []
    for index, motion in enumerate(data.motions):
        lab = np.full(motion.n_frames, "", dtype=object)
        for r in data.ranges:
            if r.motion == index:
                lab[r.start : r.stop] = r.label
        truth.append(lab)
    fps = data.motions[0].fps
    length, hop = round(0.5 * fps), 12
    out: dict[str, dict[str, float]] = {}
    for name, features in methods.items():
        per_trial = [_windows(features(m, ""), length, hop) for m in data.motions]
        scores = {}
        for held, motion in enumerate(data.motions):
            train = [i for i in range(len(data.motions)) if i != held]
            x = np.vstack([per_trial[i][0] for i in train])
            y = np.concatenate([truth[i][per_trial[i][1]] for i in train])
            keep = y != ""
            model = RawNN().fit(x[keep], y[keep])
            windows, ends = per_trial[held]
            predicted = np.full(motion.n_frames, "", dtype=object)
            for label, end in zip(model.predict(windows), ends, strict=True):
                predicted[end : end + hop] = label
            lab = truth[held]
            scored = lab != ""
            scores[Path(motion.name).stem] = float(np.mean(predicted[scored] == lab[scored]))
        scores["mean"] = float(np.mean(list(scores.values())))
        out[name] = scores
        print(f"CMU leave one trial out, streamed, {name}: " + ", ".join(f"{k} {v:.3f}" for k, v in scores.items()))
    return out


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    args = harness.parse(parser)
    began = time.perf_counter()
    report: dict[str, object] = {
        "hdm05": hdm05(
            {"rotations": rotations, "positions": positions(CANONICAL), "positions, own skeleton": positions()}
        ),
        "cmu": cmu(
            {
                "rotations": rotations,
                "positions": positions(CANONICAL),
                "positions + velocity": with_velocity(positions(CANONICAL), 120.0),
            }
        ),
    }
    report["seconds"] = round(time.perf_counter() - began, 1)
    harness.finish(args, report)


if __name__ == "__main__":
    main()
