"""The live recognizer's cost with pose features against rotation features, side by side.

A vocabulary of each representation (``--features rotations`` and ``positions``, every other
setting the default), one of positions whose novelty is decided by rotations
(``--features positions --novelty relative --novelty-features rotations``) and one of the pose
settings the README gives for new performers (``--features positions --novelty relative
--unknown-calibration groups --false-unknown 0.02``) is trained on three
CMU trials, and the fourth (``--trial``, default 14_14) is pushed frame by frame through an
:class:`~primitives.recognize.recognizer.OnlineRecognizer` of each, alternating ``--rounds``
times in one process. Reported per vocabulary: the median time of a push that makes a decision
(the window's features, descriptor, nearest points and decoder: a decision's cost), its p99,
and of a push that only stores the frame; and the ratios of the decision cost to rotations'
(positions' is to be at most 1.2).

    python -m bench pose_live [--trial 14_14] [--rounds 3] [--json]
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

from bench import harness
from bench.common import cmu_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.loading import load_labeled  # noqa: E402
from primitives.recognize.recognizer import OnlineRecognizer  # noqa: E402
from primitives.training.config import TrainerConfig  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary  # noqa: E402

FEATURES: tuple[Literal["rotations", "positions"], ...] = ("rotations", "positions")
#: The vocabulary of positions whose unknown is decided by a rotations novelty source.
SOURCED = "positions, rotations novelty"
#: The pose settings for new performers (README, "Limits").
POSED = "positions, relative, groups"
CONFIGS: dict[str, TrainerConfig] = {name: TrainerConfig(features=name) for name in FEATURES} | {
    SOURCED: TrainerConfig(features="positions", novelty="relative", novelty_features="rotations"),
    POSED: TrainerConfig(features="positions", novelty="relative", unknown_calibration="groups", false_unknown=0.02),
}


def _push_times(vocab: Vocabulary, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Seconds of every push that made a decision, and of every other push."""
    recognizer = OnlineRecognizer(vocab)
    deciding: list[float] = []
    storing: list[float] = []
    for frame in values:
        due = recognizer.frames_to_decision == 1
        began = time.perf_counter()
        recognizer.push(frame)
        (deciding if due else storing).append(time.perf_counter() - began)
    return np.array(deciding), np.array(storing)


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--trial", default="14_14", help="the CMU trial streamed (default 14_14)")
    parser.add_argument("--rounds", type=int, default=3, help="alternations of the two recognizers (default 3)")
    args = harness.parse(parser)
    data = load_labeled(need(cmu_dir()) / "segments.csv")
    trials = {Path(g).stem: g for g in data.groups}  # a trial's group is its file
    if args.trial not in trials:
        raise SystemExit(f"--trial {args.trial!r} is not one of the trials {sorted(trials)}")
    training, held = data.split(trials[args.trial])
    values = np.asarray(held.motions[0].values, dtype=np.float64)
    vocabs = {name: train(training.motions, training.ranges, config) for name, config in CONFIGS.items()}
    times: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {name: [] for name in CONFIGS}
    for name in CONFIGS:  # the compiled kernels loaded, not counted
        _push_times(vocabs[name], values[:240])
    for _ in range(args.rounds):
        for name in CONFIGS:
            times[name].append(_push_times(vocabs[name], values))
    report: dict[str, object] = {"trial": args.trial, "frames": len(values), "rounds": args.rounds}
    for name in CONFIGS:
        deciding = np.concatenate([d for d, _ in times[name]]) * 1e6
        storing = np.concatenate([s for _, s in times[name]]) * 1e6
        report[name] = {
            "decision_us_p50": round(float(np.median(deciding)), 1),
            "decision_us_p99": round(float(np.percentile(deciding, 99)), 1),
            "store_us_p50": round(float(np.median(storing)), 2),
            "decisions": int(deciding.size),
            "units": vocabs[name].n_units,
        }
        print(f"{name}: {report[name]}")
    rot = report["rotations"]
    assert isinstance(rot, dict)
    keys = ("decision_us_p50", "decision_us_p99")
    for name, key in (("positions", "positions"), (SOURCED, "sourced"), (POSED, "posed")):
        other = report[name]
        assert isinstance(other, dict)
        ratio = report[f"decision_ratio_{key}_to_rotations"] = {k: round(other[k] / rot[k], 3) for k in keys}
        print(f"{name} / rotations: {ratio}")
    harness.finish(args, report)


if __name__ == "__main__":
    main()
