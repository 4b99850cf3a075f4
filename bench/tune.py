"""Choose streaming defaults by nested cross-validation over the CMU training trials.

For each held-out trial, every candidate setting is scored by leave-one-trial-out over the
three remaining (training) trials only; the best inner mean ``accuracy_known`` is then scored
once on the held-out trial. No held-out trial influences the setting it is scored with.

The candidates are the product of the ``--grid`` values (``TrainerConfig`` fields; default:
window 0.5 or 1.0 s crossed with c_atn 1 or 10). Behaviors take no part in recognition, so
every training here skips them (the figures are those of ``primitives evaluate --stream``).

    python bench/tune.py [--grid descriptor_spread=2,8,16 ...] [--clustering ward] [--json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

from bench import harness
from bench.common import add_clustering_option, cmu_folds, cmu_rows, figure, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.evaluation.choice import choose  # noqa: E402
from primitives.evaluation.contract import evaluate  # noqa: E402
from primitives.training.trainer import TrainerConfig  # noqa: E402

GRID = {
    "window_seconds": [0.5, 1.0],
    "c_atn": [1.0, 10.0],
}


def grid_option(text: str) -> tuple[str, list[float]]:
    """``NAME=V1,V2,...`` as a field of TrainerConfig and its numeric values."""
    name, _, values = text.partition("=")
    if name not in TrainerConfig.model_fields or not values:
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2,... with NAME a trainer setting, got {text!r}")
    try:
        return name, [float(v) for v in values.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"values of {name} must be numbers, got {values!r}") from None


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument(
        "--grid", type=grid_option, nargs="+", default=None, help="NAME=V1,V2,... (default: window x c_atn)"
    )
    add_clustering_option(parser)
    args = harness.parse(parser)
    grid = dict(args.grid) if args.grid else GRID
    base = {"clustering": args.clustering, "behavior_iterations": 0}
    trials = sorted({r["file"] for r in cmu_rows()})
    candidates = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    report = []
    t0 = time.perf_counter()
    for held_out in trials:
        inner_trials = [t for t in trials if t != held_out]
        per_fold: dict[str, list[float]] = {}
        for i, cand in enumerate(candidates):
            per_fold[str(i)] = [
                figure(evaluate(tr, te, True, TrainerConfig.model_validate(base | cand)), "accuracy_known")
                for _, tr, te in cmu_folds(inner_trials)
            ]
            print(f"  {Path(held_out).stem} inner {cand} -> {np.mean(per_fold[str(i)]):.3f}", flush=True)
        choice = choose(per_fold)  # the best inner mean, ties to the first listed
        best_score, best = choice.means[choice.chosen], candidates[int(choice.chosen)]
        ((_, tr, te),) = [f for f in cmu_folds(trials) if f[0] == Path(held_out).stem]
        outer = evaluate(tr, te, True, TrainerConfig.model_validate(base | best))
        report.append(
            {
                "held_out": Path(held_out).stem,
                "chosen": best,
                "inner": best_score,
                "accuracy_known": outer["accuracy_known"],
                "ari": outer["ari"],
            }
        )
        print(json.dumps(report[-1]), flush=True)
    final = {"grid": grid, "clustering": args.clustering, "folds": report, "seconds": time.perf_counter() - t0}
    if not args.json:
        print(json.dumps(final, indent=1))
    harness.finish(args, final)


if __name__ == "__main__":
    main()
