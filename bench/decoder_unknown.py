"""Unknown detection by the decoders: the novelty summed over time beside one window's distance.

Table 2b's protocol (``bench/compare.py``): leave one trial *and* one class out of the CMU
exercises (ArmCircle, Jog, Squat: 9 runs); train on the other trials without the class and
stream the whole held-out trial, so the class's frames there are unseen motion. For every
decoder, on the same vocabulary: the AUROC of the nearest distance (``unknown_auroc``, what
every decoder shares), of the novelty the rule decides by (``unknown_auroc_rule``: under
``--novelty relative`` or a novelty source that score, else the distance), of the decoder's own novelty where it has one
(``unknown_auroc_decoder``: the evidence and segments decoders' lead of the best path ending
in ``unknown`` over every label's), the recall of the unseen frames as ``unknown`` and the
false unknowns on known ones at the vocabulary's threshold. Each figure is the mean over the
runs, with the smallest and largest. ``auto`` is the decoder the default ``--decoder auto``
chooses on each run's training trials (the vocabulary is trained with it; the others decode
the same vocabulary). The issue's targets: AUROC >= 0.92, recall >= 0.70 at false unknowns
<= 0.05.

    python -m bench decoder_unknown [--novelty relative] [--features positions]
        [--novelty-features rotations] [--false-unknown RATE] [--unknown-calibration groups] [--json]
"""

from __future__ import annotations

import sys
import time

from bench import harness
from bench.common import cmu_class_folds, cmu_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.loading import load_labeled  # noqa: E402
from primitives.evaluation.contract import evaluate_vocabulary  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.manifest import RecognizerSettings  # noqa: E402

CLASSES = ["ArmCircle", "Jog", "Squat"]
DECODERS = {
    "auto": RecognizerSettings(decoder="auto"),
    "majority": RecognizerSettings(),
    "hysteresis M=5": RecognizerSettings(decoder="hysteresis", min_decisions=5),
    "evidence 2": RecognizerSettings(decoder="evidence", switch_cost=2.0),
    "segments 1": RecognizerSettings(decoder="segments", switch_cost=1.0),
    "segments 2": RecognizerSettings(decoder="segments", switch_cost=2.0),
    "segments 4": RecognizerSettings(decoder="segments", switch_cost=4.0),
}
KEYS = ("unknown_auroc", "unknown_auroc_rule", "unknown_auroc_decoder", "unknown_recall", "false_unknown_rate")


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument(
        "--novelty", choices=["distance", "relative"], default="distance", help="the unknown rule (default distance)"
    )
    parser.add_argument(
        "--features", choices=["rotations", "positions"], default="rotations", help="recognition features"
    )
    parser.add_argument(
        "--novelty-features", choices=["same", "rotations", "positions"], default="same",
        help="the features whose novelty decides unknown (default: the recognition features')",
    )  # fmt: skip
    parser.add_argument("--false-unknown", type=float, help="the split-conformal false-unknown rate (default: none)")
    parser.add_argument(
        "--unknown-calibration", choices=["pooled", "groups"], default="pooled",
        help="the threshold from all training points' scores, or each group's and then the largest (default pooled)",
    )  # fmt: skip
    args = harness.parse(parser)
    need(cmu_dir())
    t0 = time.perf_counter()
    runs: dict[str, dict[str, list[float]]] = {name: {k: [] for k in KEYS} for name in DECODERS}
    folds = []
    for held, trial, train_csv, test_csv in cmu_class_folds(CLASSES):
        training, test = load_labeled(train_csv), load_labeled(test_csv)
        config = TrainerConfig(
            novelty=args.novelty, features=args.features, novelty_features=args.novelty_features,
            false_unknown=args.false_unknown, unknown_calibration=args.unknown_calibration,
        )  # fmt: skip
        vocab = train(training.motions, training.ranges, config, recognizer=DECODERS["auto"])
        chose = vocab.recognizer.decoder_reason
        fold: dict[str, object] = {"held_out_class": held, "trial": trial, "auto_chose": chose}
        for name, settings in DECODERS.items():
            decoding = vocab if name == "auto" else vocab.with_recognizer(settings)
            scored = evaluate_vocabulary(decoding, test, stream=True)
            figures = {k: scored.get(k) for k in KEYS}
            fold[name] = figures
            for k, value in figures.items():
                if isinstance(value, float):
                    runs[name][k].append(value)
        folds.append(fold)
        print(f"  {held} out, test {trial} done", file=sys.stderr, flush=True)
    seconds = round(time.perf_counter() - t0, 1)
    report: dict[str, object] = {
        "novelty": args.novelty, "features": args.features, "novelty_features": args.novelty_features,
        "false_unknown": args.false_unknown, "unknown_calibration": args.unknown_calibration,
        "runs": len(folds), "folds": folds, "seconds": seconds,
    }  # fmt: skip
    for name in DECODERS:
        summary = {
            k: {"mean": round(float(np.mean(v)), 3), "min": round(min(v), 3), "max": round(max(v), 3)}
            for k, v in runs[name].items()
            if v
        }
        report[name] = summary
        print(
            f"{name}: " + ", ".join(f"{k} {s['mean']:.3f} ({s['min']:.3f}-{s['max']:.3f})" for k, s in summary.items())
        )
    harness.finish(args, report)


if __name__ == "__main__":
    main()
