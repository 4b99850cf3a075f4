"""Primitives on instances they never saw: leave one instance out, per action unit.

For every action primitive with at least four instances, each instance in turn is held out: the
primitive is rebuilt from the others and synthesized at the held-out instance's parameters (its
embedding's coordinates, the paper's "adverbs"), by radial basis ("verbs and adverbs") and by
Shepard interpolation; two baselines use the same instances: the unit's mean trajectory and the
instance nearest in parameters. The error is the joint-angle RMS (degrees) between the
time-normalized trajectories, over the channels that move in the unit (range over its instances
above one degree), and the duration error in percent. The parameter axes come from all the
unit's instances (a linear map of the embedding, which a new instance has too).

    python bench/primitive_generalization.py [--data] [--json]

Synthetic: the default training set. ``--data``: also CMU (all four trials) and HDM05
(``train.csv``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from bench import harness
from bench.common import cmu_dir, hdm05_dir, need, single_thread

single_thread()

from primitives.synthesis.action import ActionPrimitive  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary  # noqa: E402

METHODS = ("rbf", "shepard", "mean", "nearest")


def held_out_errors(primitive: ActionPrimitive) -> dict[str, list[float]]:
    """Per held-out instance, each method's trajectory RMS (degrees) and duration error (%)."""
    moving = np.ptp(primitive.instances, axis=(0, 1)) > 1.0
    out: dict[str, list[float]] = {key: [] for m in METHODS for key in (m, f"{m}_duration")}
    n = len(primitive.instances)
    for i in range(n):
        rest = np.delete(np.arange(n), i)
        others = ActionPrimitive(
            primitive.unit, primitive.name, primitive.instances[rest], primitive.durations[rest],
            primitive.params[rest], primitive.param_mean, primitive.param_axes, primitive.fps,
        )  # fmt: skip
        truth, duration = primitive.instances[i], primitive.durations[i]
        nearest = int(np.argmin(((others.params - primitive.params[i]) ** 2).sum(axis=1)))
        guesses = {
            "rbf": others.interpolate(primitive.params[i], "rbf"),
            "shepard": others.interpolate(primitive.params[i], "shepard"),
        }
        trajectories = {name: g.trajectory for name, g in guesses.items()}
        durations = {name: g.duration for name, g in guesses.items()}
        trajectories["mean"], durations["mean"] = others.instances.mean(axis=0), float(others.durations.mean())
        trajectories["nearest"], durations["nearest"] = others.instances[nearest], float(others.durations[nearest])
        for name in METHODS:
            diff = (trajectories[name] - truth)[:, moving]
            out[name].append(float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0)
            out[f"{name}_duration"].append(100.0 * abs(durations[name] - duration) / duration)
    return out


def table(vocab: Vocabulary, name: str) -> dict[str, Any]:
    """The data set's row: pooled means over held-out instances, and units where RBF beats both baselines."""
    pooled: dict[str, list[float]] = {}
    units = wins = 0
    for primitive in vocab.primitives.values():
        if len(primitive.instances) < 4:
            continue
        errors = held_out_errors(primitive)
        units += 1
        rbf = np.mean(errors["rbf"])
        wins += int(rbf < np.mean(errors["mean"]) and rbf < np.mean(errors["nearest"]))
        for key, values in errors.items():
            pooled.setdefault(key, []).extend(values)
    row: dict[str, Any] = {"data": name, "units": units, "instances": len(pooled.get("rbf", []))}
    for key, values in pooled.items():
        row[f"{key}_rms_deg" if not key.endswith("_duration") else f"{key}_pct"] = round(float(np.mean(values)), 3)
    row["units_rbf_beats_both_baselines"] = wins
    return row


def vocabularies(data: bool) -> list[tuple[str, Vocabulary]]:
    from primitives.data.loading import load_labeled
    from primitives.data.synthetic import default_training_set
    from primitives.training.trainer import train

    motions, ranges = default_training_set()
    out = [("synthetic", train(motions, ranges))]
    if data:
        for name, csv in (("cmu", need(cmu_dir()) / "segments.csv"), ("hdm05", need(hdm05_dir()) / "train.csv")):
            labeled = load_labeled(csv)
            out.append((name, train(labeled.motions, labeled.ranges)))
    return out


def main() -> None:
    parser = harness.parser(__doc__, mocap=True, data_alias=False)
    parser.add_argument("--data", action="store_true", help="also CMU and HDM05 (../shared/mocap)")
    args = harness.parse(parser)
    rows = []
    for name, vocab in vocabularies(args.data):
        t0 = time.perf_counter()
        row = table(vocab, name)
        row["seconds"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
        print(
            f"{name:>9}: {row['units']} units, {row['instances']} held-out instances; RMS deg "
            + ", ".join(f"{m} {row.get(f'{m}_rms_deg', float('nan')):.2f}" for m in METHODS)
            + f"; duration error % rbf {row.get('rbf_duration_pct', float('nan')):.1f}, "
            f"mean {row.get('mean_duration_pct', float('nan')):.1f}; "
            f"RBF below both baselines in {row['units_rbf_beats_both_baselines']} of {row['units']} units",
            flush=True,
        )
    harness.finish(args, {"rows": rows})


if __name__ == "__main__":
    main()
