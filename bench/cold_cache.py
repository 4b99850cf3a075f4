"""What a pause costs the next piece of work on this machine: the service's cold-cache floor.

At 120 Hz a performer's frame comes every 8.3 ms, and the service's work on it is far shorter,
so the work starts after a pause. This measures how much slower the same work runs after one:

1. A fixed small workload (20 products of a 30 x 30 matrix and a vector, each with an addition
   and a sum: the size of a decision's numpy calls) back to back, and after pauses of 0.1, 1,
   8.3 and 30 ms, spent either asleep (``time.sleep``) or spinning on the clock in the same
   thread (the CPU never idle).
2. The performer pipeline itself (``PerformerPipeline.push``, a vocabulary of the embedded
   default at 120 fps): its frames back to back, and paced at 120 Hz asleep and spinning; per
   frame p50 and p99, and the median of the decision frames (the slowest 1/12). Paced asleep
   once more with the service's rehearsal (``service.rehearsal.Rehearsal``): one decision on a
   throwaway performer 2 ms before each decision frame, as an idle service worker makes it.

If spinning does not keep the work fast, the slowdown is not the CPU's idle states nor the
scheduler's wake-up: the caches are refilled by other work on the host while this process
waits. The service's levers are then less distinct work per frame, and the same work done
just before the frame comes (the rehearsal row).

    python bench/cold_cache.py [--repeat 300] [--json]

Prints the medians and their ratio to back to back; with ``--json``, one JSON object last with
``rows`` (``part``, ``pause_ms``, ``wait``, ``median_us``, ``p90_us``; the pipeline's rows add
``p99_us`` and ``decision_us``, and its ``wait`` is ``none``, ``sleep``, ``spin`` or
``sleep_rehearsed``) and ``ratios`` (paused over back to back, by row).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from bench import harness
from bench.common import single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.synthetic import default_training_set, perform  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary  # noqa: E402
from service.pipeline import PerformerPipeline  # noqa: E402
from service.rehearsal import Rehearsal  # noqa: E402
from service.schemas import layout_id  # noqa: E402
from service.settings import PipelineSettings  # noqa: E402

RATE = 120.0
#: Seconds before a decision frame that the service's rehearsal runs (its default).
LEAD = 0.002
PAUSES_MS = (0.0, 0.1, 1.0, 1000.0 / RATE, 30.0)


def spin(seconds: float) -> None:
    """Wait ``seconds`` on the clock without leaving the CPU."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def workload(matrix: np.ndarray, vector: np.ndarray) -> None:
    """Twenty small products with an addition and a sum each."""
    for _ in range(20):
        product = matrix @ vector
        product = product + 1.0
        product.sum()


def paused_workload(pause_s: float, wait: Callable[[float], None], repeat: int) -> np.ndarray:
    """The workload's times (us) after each pause."""
    rng = np.random.default_rng(0)
    matrix, vector = rng.random((30, 30)), rng.random(30)
    times = np.empty(repeat)
    for i in range(repeat):
        if pause_s > 0:
            wait(pause_s)
        began = time.perf_counter()
        workload(matrix, vector)
        times[i] = time.perf_counter() - began
    return times * 1e6


def paced_pipeline(
    vocab: Vocabulary, values: np.ndarray, wait: Callable[[float], None] | None, rehearsal: Rehearsal | None = None
) -> np.ndarray:
    """Per-frame times (us) of one performer's pipeline, the frames at 120 Hz (``wait``) or back to
    back; with ``rehearsal``, one rehearsed decision ``LEAD`` seconds before each decision frame."""
    pipeline = PerformerPipeline(vocab, "cold")
    times = np.empty(len(values))
    start = time.perf_counter()
    for i, row in enumerate(values):
        if wait is not None:
            if rehearsal is not None and pipeline.frames_to_decision == 1:
                wait(max(0.0, start + i / RATE - LEAD - time.perf_counter()))
                rehearsal.run()
            wait(max(0.0, start + i / RATE - time.perf_counter()))
        began = time.perf_counter()
        pipeline.push(i, i / RATE, row)
        times[i] = time.perf_counter() - began
    return times * 1e6


def main() -> None:
    parser = harness.parser(__doc__, mocap=False)
    parser.add_argument("--repeat", type=int, default=300, help="workload runs per pause (default 300)")
    parser.add_argument("--frames", type=int, default=2400, help="pipeline frames per pacing (default 2400, 20 s)")
    args = harness.parse(parser)
    if args.repeat < 10 or args.frames < 240:
        parser.error(f"--repeat must be >= 10 and --frames >= 240, got {args.repeat} and {args.frames}")
    rows: list[dict[str, object]] = []
    ratios: dict[str, float] = {}
    print("a fixed workload (20 small products) after a pause, us:")
    base = float(np.median(paused_workload(0.0, spin, args.repeat)))
    for pause in PAUSES_MS:
        for name, wait in (("sleep", time.sleep), ("spin", spin)):
            if pause == 0 and name == "sleep":
                continue
            times = paused_workload(pause / 1000, wait, args.repeat)
            median, p90 = float(np.median(times)), float(np.percentile(times, 90))
            label = "back to back" if pause == 0 else f"{pause:5.1f} ms {name}"
            print(f"  {label:>16}: median {median:7.1f}  p90 {p90:7.1f}  ({median / base:.2f}x)")
            rows.append({"part": "workload", "pause_ms": pause, "wait": name if pause else "none",
                         "median_us": median, "p90_us": p90})  # fmt: skip
            if pause:
                ratios[f"workload_{pause:g}ms_{name}"] = median / base
    motions, ranges = default_training_set(fps=RATE)
    vocab = train(motions, ranges)
    values = perform(seed=50, fps=RATE).motion.values[: args.frames]
    every = 1000.0 / RATE
    print(f"the performer pipeline, {len(values)} frames, us per frame:")
    decision_base = 0.0
    rehearsal = Rehearsal(vocab, PipelineSettings(), layout_id(vocab.channels))
    pacings = (("none", None), ("sleep", time.sleep), ("spin", spin), ("sleep_rehearsed", time.sleep))
    for name, pacing in pacings:
        times = paced_pipeline(vocab, values, pacing, rehearsal if name == "sleep_rehearsed" else None)
        p50, p90, p99 = (float(x) for x in np.percentile(times, [50, 90, 99]))
        decision = float(np.median(times[times >= np.percentile(times, 100 - 100 / 12)]))
        rows.append({"part": "pipeline", "pause_ms": every if pacing else 0.0, "wait": name,
                     "median_us": p50, "p90_us": p90, "p99_us": p99, "decision_us": decision})  # fmt: skip
        if pacing is None:
            decision_base = decision
        else:
            ratios[f"pipeline_decision_{name}"] = decision / decision_base
        label = "back to back" if pacing is None else f"120 Hz, {name.replace('_', ', ')}"
        print(f"  {label:>24}: p50 {p50:7.1f}  p99 {p99:7.1f}  decision frames {decision:7.1f}")
    harness.finish(args, {"rows": rows, "ratios": ratios})


if __name__ == "__main__":
    main()
