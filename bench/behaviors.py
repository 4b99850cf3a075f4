"""The paper's behavior result on synthetic performances of many seeds (section 6.1).

For each seed, the default training set (two performances) is trained with the defaults and
checked for what the tests check on seed 0:

- each punch (left, right) is a coherent behavior whose actions include assume posture, reach
  back, punch and return in this cyclic order;
- a group made only of semaphore letters exists and is not coherent, and no coherent behavior
  is mostly semaphore letters.

Also printed: action-unit and behavior-unit ARI against the truth, and the counts. The
baseline, side by side: the same check with the adjacent-temporal-neighbour weight of windows
(c_atn = 10) used for the segments.

    python bench/behaviors.py [--seeds 10] [--first-seed 0] [--join-share 0.5] [--clustering ward] [--json]

``--clustering`` derives the action units another way (``TrainerConfig.clustering``) in both
configurations.

``--first-seed`` moves the seeds (``first, first + 10, ...``): the behavior stage's joining
share was chosen on ``--first-seed 1000``, apart from the default seeds this reports.
"""

from __future__ import annotations

from collections import Counter

from bench import harness
from bench.common import add_clustering_option, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.synthetic import default_training_set, perform  # noqa: E402
from primitives.evaluation.metrics import adjusted_rand_index  # noqa: E402
from primitives.training.trainer import TrainerConfig, train  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary, base_label  # noqa: E402


def _cyclic(sequence: list[str], wanted: list[str]) -> bool:
    firsts = [sequence.index(w) for w in wanted]
    k = firsts.index(min(firsts))
    rotated = firsts[k:] + firsts[:k]
    return rotated == sorted(rotated)


def result_groups(vocab: Vocabulary) -> np.ndarray:
    """The behavior unit of every training point."""
    if vocab.behavior is None:
        raise SystemExit("the vocabulary has no behavior stage (behavior_iterations = 0?)")
    return vocab.behavior.units


def check(vocab: Vocabulary, behavior_truth: np.ndarray) -> dict[str, bool]:
    """The paper's two findings on one trained vocabulary."""
    groups = result_groups(vocab)

    def majority(b: int) -> tuple[str, float]:
        label, count = Counter(behavior_truth[groups == b]).most_common(1)[0]
        return str(label), count / int((groups == b).sum())

    out = {}
    for side in ("left", "right"):
        found = [b for b in vocab.behaviors if b.coherent and majority(b.id)[0] == f"punch_{side}"]
        wanted = [f"assume_posture_{side}", f"reach_back_{side}", f"punch_{side}", f"return_{side}"]
        actions = [base_label(vocab.unit_names[a]) for a in found[0].actions] if found else []
        out[f"punch_{side}"] = set(wanted) <= set(actions) and _cyclic(actions, wanted)
    alone = [b for b in vocab.behaviors if majority(b.id) == ("semaphore", 1.0)]
    mostly = [b for b in vocab.behaviors if majority(b.id)[0] == "semaphore" and majority(b.id)[1] >= 0.5]
    out["semaphore"] = bool(alone) and not any(b.coherent for b in alone) and not any(b.coherent for b in mostly)
    return out


def main() -> None:
    parser = harness.parser(__doc__, mocap=False)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first, first + 10, ... (default 0)")
    parser.add_argument(
        "--join-share", type=float, default=None, help="TrainerConfig.behavior_join_share (default: the trainer's)"
    )
    add_clustering_option(parser)
    args = harness.parse(parser)
    base = TrainerConfig(clustering=args.clustering)
    if args.join_share is not None:
        base = TrainerConfig(clustering=args.clustering, behavior_join_share=args.join_share)
    per_seed: list[dict[str, object]] = []
    totals: dict[str, Counter[str]] = {"default": Counter(), "c_atn=10": Counter()}
    for k in range(args.seeds):
        seed = args.first_seed + 10 * k
        motions, ranges = default_training_set(seed=seed)
        performed = [a for j in range(2) for a in perform(seed=seed + j).actions]
        actions, behaviors = np.array([a.action for a in performed]), np.array([a.behavior for a in performed])
        for name, config in (("default", base), ("c_atn=10", base.model_copy(update={"c_atn": 10.0}))):
            vocab = train(motions, ranges, config)
            result = check(vocab, behaviors)
            totals[name].update(key for key, ok in result.items() if ok)
            ari_a = adjusted_rand_index(actions, vocab.units)
            ari_b = adjusted_rand_index(behaviors, result_groups(vocab))
            method = vocab.manifest.clustering.method
            per_seed.append({"seed": seed, "config": name, "clustering": method, "n_units": vocab.n_units}
                            | {"unit_ari": ari_a, "behavior_ari": ari_b, **result})  # fmt: skip
            print(
                f"seed {seed:3d} {name:9s}: {vocab.n_units} {method} units (ARI {ari_a:.3f}), "
                f"{len(vocab.behaviors)} behavior groups (ARI {ari_b:.3f}); "
                + ", ".join(f"{key} {'yes' if ok else 'no'}" for key, ok in result.items()),
                flush=True,
            )
    for name, counts in totals.items():
        print(
            f"{name}: "
            + ", ".join(
                f"{key} in {counts[key]}/{args.seeds} seeds" for key in ("punch_left", "punch_right", "semaphore")
            )
        )
    share = base.behavior_join_share
    summary = {"seeds": per_seed, "totals": {name: dict(counts) for name, counts in totals.items()}}
    harness.finish(args, summary | {"first_seed": args.first_seed, "join_share": share, "clustering": args.clustering})


if __name__ == "__main__":
    main()
