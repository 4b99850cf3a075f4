"""Other novelty scores against the nearest distance: leave one trial and one class out, per window.

Table 2b's protocol (``bench/compare.py``: the CMU exercises, for ArmCircle, Jog and Squat each
trial that holds the class is the test, the other trials without the class the training): how
well each score ranks the held-out class's windows above the known classes' (the AUROC over the
test trial's labelled windows, a window every 12 frames). The vocabulary is trained with fixed
units (``ward``, split by label) on the training part; the reference is its training motions'
windows inside their labelled ranges, cut every 12 frames as the test's are (so the baseline,
``nearest``, is the project's nearest distance up to the reference's spacing). The scores:

- ``nearest``: the distance to the nearest reference window, all substructures side by side;
- ``substructure max`` / ``substructure sum``: each substructure's own nearest distance over its
  median between-motion nearest distance (each training motion's windows against the other
  motions'), their maximum / sum of squares: novelty in one limb not diluted by the others;
- ``chain K``: the mean distance of the test's last K windows to K consecutive windows of one
  training range (the best such run): novelty as a trajectory no training motion follows;
- ``rotations + positions min`` / ``sum``: the nearest distances of a rotations and a positions
  vocabulary, each over its median between-motion distance;
- ``relative`` (the nearest label's distance over the mean of the labels', ``--novelty
  relative``'s score) and ``twice nearest minus second`` (of the two nearest labels), each
  label's distance that of its nearest reference window;
- ``learned``: a logistic regression over six such features of the labels' distances (the log
  of the nearest, the second and the mean; nearest over mean, over second; twice the nearest
  minus the second) fitted on the training windows alone, each against the other motions'
  windows: as known with every label, and as unseen with its own label taken away; ``learned,
  last 4``: its mean over the last 4 windows.

For ``nearest`` and ``learned`` also the recall of the unseen windows and the false unknowns
of the known ones at a threshold set on the training windows as known (their 95% quantile).

    python bench/novelty_scores.py [--json]
"""

from __future__ import annotations

import sys

import numpy as np

from bench import harness
from bench.common import cmu_class_folds, frame_labels, single_thread

single_thread()

from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.evaluation.metrics import auroc  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary  # noqa: E402

HOP = 12
CHAINS = (3, 6, 12)


def distances(x: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Euclidean distances (m, n) between the rows of ``x`` and of ``reference``."""
    d2 = np.einsum("ij,ij->i", x, x)[:, None] + np.einsum("ij,ij->i", reference, reference)[None] - 2 * x @ reference.T
    return np.sqrt(np.maximum(d2, 0.0))


def chain(d: np.ndarray, previous: np.ndarray, k: int) -> np.ndarray:
    """Per test window, the least mean distance of its last ``k`` windows to ``k`` consecutive
    reference windows (``previous[j]``: the window before ``j`` in its range, -1 at a start)."""
    total = d.copy()
    linked = previous >= 0
    for _ in range(1, k):
        before = np.full_like(total, np.inf)
        before[1:, linked] = total[:-1][:, previous[linked]]
        total = d + before
    return total.min(axis=1) / k


def reference(vocab: Vocabulary, data: LabeledData) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
    """The training windows per substructure, each one's predecessor in its range, its motion and
    its label."""
    length = vocab.manifest.window_frames
    blocks: list[list[np.ndarray]] = []
    previous: list[int] = []
    motion: list[int] = []
    label: list[str] = []
    for i, m in enumerate(data.motions):
        features = vocab.frame_features(m.values)
        for r in (r for r in data.ranges if r.motion == i):
            stop = m.n_frames if r.stop is None else r.stop
            ends = np.arange((r.start or 0) + length - 1, stop, HOP)
            if len(ends):
                blocks.append(vocab.window_points(features, ends, length))
                previous += [-1, *range(len(motion), len(motion) + len(ends) - 1)]
                motion += [i] * len(ends)
                label += [str(r.label)] * len(ends)
    parts = [np.vstack([b[s] for b in blocks]) for s in range(len(blocks[0]))]
    return parts, np.array(previous), np.array(motion), np.array(label)


def by_label(d: np.ndarray, labels: np.ndarray, names: list[str]) -> np.ndarray:
    """Per row of ``d`` (distances to the reference windows), each label's nearest (``inf``: none)."""
    out = np.full((d.shape[0], len(names)), np.inf)
    for j, name in enumerate(names):
        if (labels == name).any():
            out[:, j] = d[:, labels == name].min(axis=1)
    return out


def label_features(per_label: np.ndarray) -> np.ndarray:
    """The learned score's features of each row of per-label distances (two finite at least)."""
    ranked = np.sort(per_label, axis=1)
    finite = np.isfinite(per_label)
    nearest, second = ranked[:, 0], ranked[:, 1]
    mean = np.where(finite, per_label, 0.0).sum(axis=1) / finite.sum(axis=1)
    return np.column_stack(
        [np.log(nearest), np.log(second), np.log(mean), nearest / mean, nearest / second, 2 * nearest - second]
    )


def learned(
    body: np.ndarray,
    motion: np.ndarray,
    labels: np.ndarray,
    test_per_label: np.ndarray,
    names: list[str],
    scale: float,
) -> tuple[np.ndarray, float, float]:
    """The learned score of the test windows, its threshold, and the nearest distance's, both at
    the 95% quantile of the training windows as known (each against the other motions'), their
    distances over ``scale`` as the test's are."""
    from sklearn.linear_model import LogisticRegression

    d = distances(body, body)
    d[motion[:, None] == motion[None, :]] = np.inf
    known = by_label(d, labels, names) / scale
    unseen = known.copy()
    unseen[np.arange(len(labels)), [names.index(label) for label in labels]] = np.inf
    rows = [r[np.isfinite(np.sort(r, axis=1)[:, 1])] for r in (known, unseen)]
    x = np.vstack([label_features(r) for r in rows])
    y = np.r_[np.zeros(len(rows[0])), np.ones(len(rows[1]))]
    model = LogisticRegression(max_iter=5000).fit(x, y)
    threshold = float(np.quantile(model.decision_function(label_features(rows[0])), 0.95))
    nearest_threshold = float(np.quantile(rows[0].min(axis=1), 0.95))
    return model.decision_function(label_features(test_per_label)), threshold, nearest_threshold


def trailing_mean(x: np.ndarray, k: int) -> np.ndarray:
    """Each value's mean with the ``k - 1`` before it (fewer at the start)."""
    total = np.cumsum(np.r_[0.0, x])
    i = np.arange(len(x))
    first = np.maximum(0, i - k + 1)
    return (total[i + 1] - total[first]) / (i + 1 - first)


def between_motions(points: np.ndarray, motion: np.ndarray) -> float:
    """The median distance of a training window to the nearest window of another motion."""
    nearest = [distances(points[motion == i], points[motion != i]).min(axis=1) for i in np.unique(motion)]
    return float(np.median(np.concatenate(nearest)))


def fold_scores(train_csv: object, test_csv: object) -> tuple[dict[str, np.ndarray], dict[str, float], np.ndarray]:
    """Every score of the test trial's windows, the thresholds set on the training windows, and
    the windows' labels."""
    data, test = load_labeled(train_csv), load_labeled(test_csv)  # type: ignore[arg-type]
    values = test.motions[0].values
    scores: dict[str, np.ndarray] = {}
    thresholds: dict[str, float] = {}
    scaled: dict[str, np.ndarray] = {}
    ends = np.zeros(0, dtype=np.int64)
    for features in ("rotations", "positions"):
        config = TrainerConfig(features=features, clustering="ward", label_split="on", behavior_iterations=0)
        vocab = train(data.motions, data.ranges, config)
        parts, previous, motion, labels = reference(vocab, data)
        length = vocab.manifest.window_frames
        ends = np.arange(length - 1, len(values), HOP)
        test_parts = vocab.window_points(vocab.frame_features(values), ends, length)
        body, test_body = np.hstack(parts), np.hstack(test_parts)
        d = distances(test_body, body)
        scale = between_motions(body, motion)
        scaled[features] = d.min(axis=1) / scale
        if features != "rotations":
            continue
        names = sorted(set(labels.tolist()))
        per_label = by_label(d, labels, names) / scale
        scores["nearest"] = per_label.min(axis=1)  # d's nearest, over the between-motion median
        own = np.stack(
            [distances(t, p).min(axis=1) / between_motions(p, motion) for t, p in zip(test_parts, parts, strict=True)],
            axis=1,
        )
        scores["substructure max"], scores["substructure sum"] = own.max(axis=1), (own**2).sum(axis=1)
        for k in CHAINS:
            scores[f"chain {k}"] = chain(d, previous, k)
        described = label_features(per_label)
        scores["relative"], scores["twice nearest minus second"] = described[:, 3], described[:, 5]
        scores["learned"], thresholds["learned"], thresholds["nearest"] = learned(
            body, motion, labels, per_label, names, scale
        )
        scores["learned, last 4"] = trailing_mean(scores["learned"], 4)
    scores["rotations + positions min"] = np.minimum(scaled["rotations"], scaled["positions"])
    scores["rotations + positions sum"] = scaled["rotations"] + scaled["positions"]
    return scores, thresholds, frame_labels(test)[ends]


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    args = harness.parse(parser)
    aurocs: dict[str, list[float]] = {}
    at: dict[str, list[tuple[float, float]]] = {}
    runs = []
    for held, trial, tr, te in cmu_class_folds(["ArmCircle", "Jog", "Squat"]):
        scores, thresholds, labels = fold_scores(tr, te)
        known = labels != ""
        unseen = labels[known] == held
        row = {name: auroc(score[known], unseen) for name, score in scores.items()}
        for name, value in row.items():
            if value is not None:
                aurocs.setdefault(name, []).append(value)
        called = {name: scores[name][known] > t for name, t in thresholds.items()}
        rates = {name: (float(c[unseen].mean()), float(c[~unseen].mean())) for name, c in called.items()}
        for name, pair in rates.items():
            at.setdefault(name, []).append(pair)
        runs.append({"held_out": held, "trial": trial, "auroc": row, "recall_and_false_unknowns": rates})
        print(f"  {held} out, test {trial} done", file=sys.stderr, flush=True)
    print("| score | AUROC mean | min-max over the 9 runs |")
    print("| --- | --- | --- |")
    for name, values in aurocs.items():
        print(f"| {name} | {np.mean(values):.3f} | {min(values):.3f}-{max(values):.3f} |")
    for name, pairs in at.items():
        recall, false = np.mean(pairs, axis=0)
        print(f"{name}, threshold from the training windows: recall {recall:.3f}, false unknowns {false:.3f}")
    summary = {name: float(np.mean(values)) for name, values in aurocs.items()}
    at_threshold = {name: [float(v) for v in np.mean(pairs, axis=0)] for name, pairs in at.items()}
    harness.finish(args, {"mean_auroc": summary, "recall_and_false_unknowns": at_threshold, "runs": runs})


if __name__ == "__main__":
    main()
