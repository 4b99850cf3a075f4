"""Choose streaming defaults by nested cross-validation over the CMU training trials.

For each held-out trial, every candidate setting is scored by leave-one-trial-out over the
three remaining (training) trials only; the best inner mean ``accuracy_known`` is then scored
once on the held-out trial. No held-out trial influences the setting it is scored with.

    python bench/tune.py [--json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import cmu_folds, cmu_rows, single_thread

single_thread()

from primitives.evaluation.contract import evaluate  # noqa: E402
from primitives.training.trainer import TrainerConfig  # noqa: E402

GRID = {
    "window_seconds": [0.5, 1.0],
    "c_atn": [1.0, 10.0],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="the report as one JSON line, last")
    args = parser.parse_args()
    trials = sorted({r["file"] for r in cmu_rows()})
    candidates = [dict(zip(GRID, values, strict=True)) for values in itertools.product(*GRID.values())]
    report = []
    t0 = time.perf_counter()
    for held_out in trials:
        inner_trials = [t for t in trials if t != held_out]
        scores = []
        for cand in candidates:
            inner = [
                evaluate(tr, te, True, TrainerConfig.model_validate(cand))["accuracy_known"]
                for _, tr, te in cmu_folds(inner_trials)
            ]
            scores.append((float(sum(inner) / len(inner)), cand))
            print(f"  {Path(held_out).stem} inner {cand} -> {scores[-1][0]:.3f}", flush=True)
        best_score, best = max(scores, key=lambda s: s[0])
        ((_, tr, te),) = [f for f in cmu_folds(trials) if f[0] == Path(held_out).stem]
        outer = evaluate(tr, te, True, TrainerConfig.model_validate(best))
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
    final = {"folds": report, "seconds": time.perf_counter() - t0}
    print(json.dumps(final) if args.json else json.dumps(final, indent=1))


if __name__ == "__main__":
    main()
