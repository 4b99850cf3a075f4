"""Choose the unit derivation by nested cross-validation over the CMU trials (or the HDM05 actors).

Candidates: sweep-and-prune (the paper's method), k-means on the same
body-level ST-Isomap embedding with k = 8, 12, 16, 24 (k-means is told a count, not the
labels; the labels only name its units afterwards, as they name sweep-and-prune's), and Ward
agglomeration with the count chosen by silhouette (``ward``; no count told), and each of
sweep-and-prune and Ward followed by the merge across groups (``+merge``, ``--group-merge 2``).
Sweep-and-prune is named here (the trainer's default is ``auto``, which chooses). For each
held-out trial every candidate is scored by leave-one-trial-out over the three remaining
(training) trials only, and the best is then scored once on the held-out trial. The criterion,
fixed before any run: the mean ``accuracy_known`` of the inner folds, streamed with the default
decoder; among equal means (since 2026-12-22) the fewest units, mean over the inner folds, then
the first listed, as ``--clustering auto`` takes them. Behaviors do not take part in
recognition, so the vocabularies here are trained without them (``behavior_iterations=0``)
to save time; everything else is the default.

``--data hdm05``: the same over the five HDM05 actors of the shared clips (``train_all.csv`` and
``test.csv``, as ``bench/hdm05_actors.py``), leave one actor out, each clip one segment; the
criterion is the inner mean ``accuracy`` (stream figures do not apply).

``--candidates NAME [NAME ...]`` limits the run to some of them (the choice is then among
those only). ``--neighbors K [K ...]`` crosses every candidate with ST-Isomap's neighbour count
(``n_neighbors``; the candidate is then named ``"ward K=8"``, say): the units are found in the
embedding, so the embedding's neighbourhoods are a setting of the unit derivation too.

    python bench/units_choice.py [--data cmu|hdm05] [--candidates sweep-prune ward] [--neighbors 3 5 8] [--json]
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench import harness
from bench.common import cmu_dir, figure, hdm05_dir, need, nested_splits, single_thread

single_thread()

from primitives.data.loading import LabeledData, load_labeled  # noqa: E402
from primitives.evaluation.choice import choose  # noqa: E402
from primitives.evaluation.contract import evaluate_vocabulary, unit_agreement  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402

#: R of the ``+merge`` candidates (``--group-merge``; compared among 1.0, 1.5, 2.0 on the units'
#: agreement with the labels in a scratch run, README).
GROUP_MERGE = 2.0
CANDIDATES = {
    "sweep-prune": TrainerConfig(behavior_iterations=0, clustering="sweep-prune"),
    **{
        f"kmeans k={k}": TrainerConfig(behavior_iterations=0, clustering="kmeans", n_clusters=k)
        for k in (8, 12, 16, 24)
    },
    "ward": TrainerConfig(behavior_iterations=0, clustering="ward"),
    "sweep-prune+merge": TrainerConfig(behavior_iterations=0, clustering="sweep-prune", group_merge=GROUP_MERGE),
    "ward+merge": TrainerConfig(behavior_iterations=0, clustering="ward", group_merge=GROUP_MERGE),
}
STREAM_KEYS = ("accuracy_known", "accuracy_known_by_onset", "false_unknown_rate", "edit_score", "n_runs")
SEGMENT_KEYS = ("accuracy", "false_unknown_rate", "macro_f1")


def score(
    train_data: LabeledData, test_data: LabeledData, config: TrainerConfig, stream: bool = True
) -> dict[str, float]:
    """One candidate's figures on ``test_data`` and its units' agreement with the training labels."""
    vocab = train(train_data.motions, train_data.ranges, config)
    result = evaluate_vocabulary(vocab, test_data, stream=stream)
    agreement = unit_agreement(vocab)
    return {k: figure(result, k) for k in (STREAM_KEYS if stream else SEGMENT_KEYS)} | {
        "n_units": vocab.n_units,
        "ari": agreement["ari"],
        "hungarian_accuracy": agreement["hungarian_accuracy"],
    }


def main() -> None:
    parser = harness.parser(__doc__, mocap=True, data_alias=False)
    parser.add_argument("--data", choices=["cmu", "hdm05"], default="cmu")
    parser.add_argument(
        "--candidates", nargs="+", choices=list(CANDIDATES), default=list(CANDIDATES), help="default: all"
    )
    parser.add_argument(
        "--neighbors",
        nargs="+",
        type=int,
        default=None,
        help="n_neighbors values to cross with (default: the trainer's)",
    )
    args = harness.parse(parser)
    candidates = {name: CANDIDATES[name] for name in args.candidates}
    if args.neighbors:
        candidates = {
            f"{name} K={k}": config.model_copy(update={"n_neighbors": k})
            for name, config in candidates.items()
            for k in args.neighbors
        }
    stream = args.data == "cmu"
    if stream:
        data = load_labeled(need(cmu_dir()) / "segments.csv")
    else:
        from hdm05_actors import all_actors

        need(hdm05_dir())
        data = load_labeled(all_actors(Path(tempfile.mkdtemp(prefix="units-choice-"))), group_by="actor")
    criterion, keys = ("accuracy_known", STREAM_KEYS) if stream else ("accuracy", SEGMENT_KEYS)
    t0 = time.perf_counter()
    report = []
    for held_out, outer_train, outer_test, inner_splits in nested_splits(data):
        inner: dict[str, list[float]] = {name: [] for name in candidates}
        inner_units: dict[str, list[int]] = {name: [] for name in candidates}
        for inner_train, inner_test in inner_splits:
            for name, config in candidates.items():
                scored = score(inner_train, inner_test, config, stream)
                inner[name].append(scored[criterion])
                inner_units[name].append(int(scored["n_units"]))
        # auto's rule: the best inner mean, among equal means the fewest units, then the first listed.
        choice = choose(inner, {name: [float(n) for n in units] for name, units in inner_units.items()})
        means, chosen = choice.means, choice.chosen
        outer = {name: score(outer_train, outer_test, config, stream) for name, config in candidates.items()}
        report.append(
            {
                "held_out": Path(held_out).stem,
                "inner": means,
                "inner_folds": inner,
                "inner_units": inner_units,
                "chosen": chosen,
                "outer": outer,
            }
        )
        print(
            f"{Path(held_out).stem}: inner {', '.join(f'{k} {v:.3f}' for k, v in means.items())} -> {chosen}; "
            f"held-out {chosen}: " + ", ".join(f"{k} {outer[chosen][k]:.3f}" for k in keys),
            flush=True,
        )
    print(f"{time.perf_counter() - t0:.0f} s")
    harness.finish(args, {"folds": report, "seconds": time.perf_counter() - t0})


if __name__ == "__main__":
    main()
