"""Action units against training size: does the unit count follow the data?

HDM05 clips of the training actors bd/bk/dg (``train_all.csv``, 189 clips of 11 actions):
the 57 clips of the customary ``train.csv``, those plus 63 more (120; three draws, each
class keeping its share), and all 189. Each set is trained with the default settings (units
derived without the labels, the actors as groups), and reported: the unit count, ARI, NMI
and the Hungarian-matched accuracy of the units against the labels (training clips), and the
accuracy on the customary test actors mm/tr (``test.csv``; a split that was looked at before,
so that column is not a generalization figure, and nothing is chosen on it here).

With a unit count that follows the data, the count levels off near the 11 actions as clips
are added, and ARI does not fall. ``--clustering`` trains with another unit derivation
(``TrainerConfig.clustering``: ``auto``, the default, ``sweep-prune``, ``kmeans`` or ``ward``).

    python bench/unit_growth.py [--draws 3] [--clustering ward] [--json]
"""

from __future__ import annotations

import time

from bench import harness
from bench.common import add_clustering_option, hdm05_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.evaluation.contract import evaluate_vocabulary, unit_agreement  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402


def grown(everything: LabeledData, base: set[str], size: int, seed: int) -> list[int]:
    """Rows of ``everything``: those whose file is in ``base``, plus others drawn per class up to ``size``."""
    rng = np.random.default_rng(seed)
    keep = [i for i, r in enumerate(everything.rows) if str(r.path.name) in base]
    rest = [i for i in range(len(everything.rows)) if i not in set(keep)]
    labels = np.array([str(everything.rows[i].label) for i in rest])
    need_more = size - len(keep)
    # Each class gives its share of the remaining clips (largest remainders first).
    classes, counts = np.unique(labels, return_counts=True)
    share = counts * need_more / counts.sum()
    take = np.floor(share).astype(int)
    for k in np.argsort(take - share)[: need_more - int(take.sum())]:
        take[k] += 1
    for label, n in zip(classes, take, strict=True):
        pool = [rest[j] for j in np.flatnonzero(labels == label)]
        keep += [int(i) for i in rng.choice(pool, size=int(n), replace=False)]
    return sorted(keep)


def measure(name: str, data: LabeledData, test: LabeledData, config: TrainerConfig) -> dict[str, object]:
    t0 = time.perf_counter()
    vocab = train(data.motions, data.ranges, config)
    seconds = time.perf_counter() - t0
    agreement = unit_agreement(vocab)
    scored = evaluate_vocabulary(vocab, test)
    row: dict[str, object] = {
        "set": name,
        "n_clips": len(data.ranges),
        "clustering": vocab.manifest.clustering.method,
        "clustering_scores": scored.get("clustering_scores"),
        "n_units": vocab.n_units,
        "ari": agreement["ari"],
        "nmi": agreement["nmi"],
        "hungarian_accuracy": agreement["hungarian_accuracy"],
        "test_accuracy": scored["accuracy"],
        "fit_seconds": seconds,
    }
    print(
        f"{name:<16} {len(data.ranges):>5} clips: {vocab.n_units:>3} {row['clustering']} units, "
        f"ARI {agreement['ari']:.3f}, "
        f"NMI {agreement['nmi']:.3f}, Hungarian {agreement['hungarian_accuracy']:.3f}; "
        f"customary test accuracy {scored['accuracy']:.3f} ({seconds:.0f} s)",
        flush=True,
    )
    return row


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--draws", type=int, default=3, help="draws of the 120-clip set")
    add_clustering_option(parser)
    args = harness.parse(parser)
    config = TrainerConfig(clustering=args.clustering)
    need(hdm05_dir())
    everything = load_labeled(hdm05_dir() / "train_all.csv", group_by="actor")
    test = load_labeled(hdm05_dir() / "test.csv")
    base = {r.path.name for r in load_labeled(hdm05_dir() / "train.csv", group_by="actor").rows}
    rows = [measure("train.csv", everything.subset(grown(everything, base, len(base), 0)), test, config)]
    for seed in range(args.draws):
        rows.append(measure(f"120, draw {seed}", everything.subset(grown(everything, base, 120, seed)), test, config))
    rows.append(measure("train_all.csv", everything, test, config))
    harness.finish(args, {"clustering": args.clustering, "rows": rows})


if __name__ == "__main__":
    main()
