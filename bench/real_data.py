"""The project's figures on real motion capture, with the default settings (no tuning here).

1. HDM05 cut clips: train actors bd/bk/dg, test mm/tr, segment accuracy (``primitives evaluate``).
2. CMU exercises, leave one trial out, streamed frame by frame: accuracy on known classes.
3. CMU exercises, unknown motion: leave one trial out and also one class out of training; the
   held-out class's frames in the test trial should be reported unknown.
4. The paper's claim on all CMU exercise frames: ARI of units derived with ST-Isomap vs plain
   Isomap (Jenkins' baseline K = 7, and K = 3) vs k-means (told the true k) on the raw features;
   also the units of Ward agglomeration (``--clustering ward``) on ST-Isomap and plain Isomap.

``--clustering`` derives the units of parts 1-3 another way (``TrainerConfig.clustering``).

    python bench/real_data.py [--quick] [--claim-only] [--clustering ward] [--json]
"""

from __future__ import annotations

import json
import time

from bench import harness
from bench.common import (
    add_clustering_option,
    cmu_class_folds,
    cmu_dir,
    cmu_folds,
    figure,
    hdm05_dir,
    need,
    single_thread,
)

single_thread()

import numpy as np  # noqa: E402

from primitives.data.loading import load_labeled  # noqa: E402
from primitives.evaluation.contract import evaluate, unit_agreement  # noqa: E402
from primitives.evaluation.metrics import adjusted_rand_index  # noqa: E402
from primitives.evaluation.report import Evaluation  # noqa: E402
from primitives.training.trainer import TrainerConfig, train, train_candidates  # noqa: E402
from primitives.units.clustering import kmeans  # noqa: E402


def hdm05(config: TrainerConfig | None = None) -> Evaluation:
    need(hdm05_dir())
    return evaluate(hdm05_dir() / "train.csv", hdm05_dir() / "test.csv", config=config)


def cmu_stream(config: TrainerConfig | None = None) -> dict[str, object]:
    folds = []
    for trial, tr, te in cmu_folds():
        r = evaluate(tr, te, stream=True, config=config)
        folds.append(
            {
                "test": trial,
                **{
                    k: r[k]
                    for k in (
                        "accuracy_known",
                        "false_unknown_rate",
                        "ari",
                        "n_units",
                        "latency_ms_p50",
                        "latency_ms_p99",
                    )
                },
            }
        )
        print("  ", json.dumps(folds[-1]), flush=True)
    return {
        "folds": folds,
        "mean_accuracy_known": float(np.mean([figure(f, "accuracy_known") for f in folds])),
        "mean_false_unknown_rate": float(np.mean([figure(f, "false_unknown_rate") for f in folds])),
    }


def cmu_unknown(classes: list[str], config: TrainerConfig | None = None) -> dict[str, object]:
    out = []
    for held_class, trial, tr, te in cmu_class_folds(classes):
        r = evaluate(tr, te, stream=True, config=config)
        out.append(
            {
                "held_out_class": held_class,
                "test": trial,
                "unknown_recall": r["unknown_recall"],
                "false_unknown_rate": r["false_unknown_rate"],
                "unknown_auroc": r["unknown_auroc"],
                "accuracy_known": r["accuracy_known"],
            }
        )
        print("  ", json.dumps(out[-1]), flush=True)
    return {
        "runs": out,
        "mean_unknown_recall": float(np.mean([figure(o, "unknown_recall") for o in out])),
        "mean_false_unknown_rate": float(np.mean([figure(o, "false_unknown_rate") for o in out])),
        "mean_unknown_auroc": float(np.mean([figure(o, "unknown_auroc") for o in out])),
        "mean_accuracy_known": float(np.mean([figure(o, "accuracy_known") for o in out])),
    }


#: Part 4's unit derivations, each named (the default, auto, would choose per data set).
METHODS = ("sweep-prune", "ward")


def cmu_claim() -> dict[str, float]:
    data = load_labeled(need(cmu_dir()) / "segments.csv")
    # Each embedding once, its units found both ways.
    st, ward = train_candidates(data.motions, data.ranges, TrainerConfig(), METHODS).values()
    plain = TrainerConfig(c_ctn=1, c_atn=1, nontrivial_window=0, n_neighbors=7)
    plain7, plain7_ward = train_candidates(data.motions, data.ranges, plain, METHODS).values()
    plain3_config = TrainerConfig(c_ctn=1, c_atn=1, nontrivial_window=0, n_neighbors=3, clustering="sweep-prune")
    plain3 = train(data.motions, data.ranges, plain3_config)
    k = len(st.manifest.labels)
    raw = [adjusted_rand_index(st.points.labels, kmeans(st.runtime.training.points, k, seed=s)) for s in range(5)]
    agreement, ward_agreement = unit_agreement(st), unit_agreement(ward)
    return {
        "st_isomap_units_ari": agreement["ari"],
        "st_isomap_n_units": st.n_units,
        "st_isomap_units_nmi": agreement["nmi"],
        "st_isomap_units_hungarian_accuracy": agreement["hungarian_accuracy"],
        "plain_isomap_k7_units_ari": unit_agreement(plain7)["ari"],
        "plain_isomap_k3_units_ari": unit_agreement(plain3)["ari"],
        "raw_kmeans_true_k_ari_mean": float(np.mean(raw)),
        "raw_kmeans_true_k_ari_max": float(np.max(raw)),
        "st_isomap_ward_units_ari": ward_agreement["ari"],
        "st_isomap_ward_n_units": ward.n_units,
        "st_isomap_ward_units_nmi": ward_agreement["nmi"],
        "st_isomap_ward_units_hungarian_accuracy": ward_agreement["hungarian_accuracy"],
        "plain_isomap_k7_ward_units_ari": unit_agreement(plain7_ward)["ari"],
    }


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--quick", action="store_true", help="one held-out class for the unknown test")
    parser.add_argument("--claim-only", action="store_true", help="only part 4, the units against the labels")
    add_clustering_option(parser, "the units of parts 1-3 (part 4 reports sweep-prune and ward)")
    args = harness.parse(parser)
    t0 = time.perf_counter()
    report: dict[str, object] = {"clustering": args.clustering}
    config = TrainerConfig(clustering=args.clustering)
    if not args.claim_only:
        print("HDM05 segments", flush=True)
        report["hdm05"] = hdm05(config)
        print("  ", json.dumps(report["hdm05"]), flush=True)
        print("CMU leave-one-trial-out, streamed", flush=True)
        report["cmu_stream"] = cmu_stream(config)
        print("CMU unknown classes", flush=True)
        classes = ["ArmCircle"] if args.quick else ["ArmCircle", "Jog", "Squat"]
        report["cmu_unknown"] = cmu_unknown(classes, config)
    print("CMU units vs labels (all frames)", flush=True)
    report["cmu_claim"] = cmu_claim()
    report["seconds"] = time.perf_counter() - t0
    if not args.json:
        print(json.dumps(report, indent=1, default=float))
    harness.finish(args, report)


if __name__ == "__main__":
    main()
