"""What each stream decoder adds to a decision, side by side with the majority filter.

A vocabulary of the default settings is trained on three CMU trials and the fourth
(``--trial``, default 14_14) is pushed frame by frame through an
:class:`~primitives.recognize.recognizer.OnlineRecognizer` and through a service
:class:`~service.pipeline.PerformerPipeline` (events, and the revise events of ``segments``)
with each decoder, the decoders alternating ``--rounds`` times in one process. Reported per
decoder: the median and p99 time of a push that makes a decision, and the median minus the
majority filter's (``added_us_p50``; the target is at most 50 us). The evidence and segments
decoders need the distance to every unit, which the majority filter does not: that is part of
what they add.

    python -m bench decoder_cost [--trial 14_14] [--rounds 3] [--json]
"""

from __future__ import annotations

import time
from pathlib import Path

from bench import harness
from bench.common import cmu_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.loading import load_labeled  # noqa: E402
from primitives.recognize.recognizer import OnlineRecognizer  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.manifest import RecognizerSettings  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary  # noqa: E402
from service.pipeline import PerformerPipeline  # noqa: E402

DECODERS = {
    "majority": RecognizerSettings(),
    "hysteresis M=5": RecognizerSettings(decoder="hysteresis", min_decisions=5),
    "evidence 2": RecognizerSettings(decoder="evidence", switch_cost=2.0),
    "segments 2": RecognizerSettings(decoder="segments", switch_cost=2.0),
}


def _recognizer_times(vocab: Vocabulary, values: np.ndarray) -> np.ndarray:
    """Seconds of every recognizer push that made a decision."""
    recognizer = OnlineRecognizer(vocab)
    out: list[float] = []
    for frame in values:
        due = recognizer.frames_to_decision == 1
        began = time.perf_counter()
        recognizer.push(frame)
        if due:
            out.append(time.perf_counter() - began)
    return np.array(out)


def _pipeline_times(vocab: Vocabulary, values: np.ndarray, fps: float) -> tuple[np.ndarray, int]:
    """Seconds of every pipeline push that made a decision, and the revise events published."""
    pipeline = PerformerPipeline(vocab, "p")
    out: list[float] = []
    for seq, frame in enumerate(values):
        due = pipeline.frames_to_decision == 1
        began = time.perf_counter()
        pipeline.push(seq, seq / fps, frame)
        if due:
            out.append(time.perf_counter() - began)
    return np.array(out), pipeline.counts["revisions"]


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--trial", default="14_14", help="the CMU trial streamed (default 14_14)")
    parser.add_argument("--rounds", type=int, default=3, help="alternations of the decoders (default 3)")
    args = harness.parse(parser)
    data = load_labeled(need(cmu_dir()) / "segments.csv")
    trials = {Path(g).stem: g for g in data.groups}
    if args.trial not in trials:
        raise SystemExit(f"--trial {args.trial!r} is not one of the trials {sorted(trials)}")
    training, held = data.split(trials[args.trial])
    values = np.asarray(held.motions[0].values, dtype=np.float64)
    base = train(training.motions, training.ranges)
    vocabs = {name: base.with_recognizer(settings) for name, settings in DECODERS.items()}
    fps = base.manifest.fps
    for vocab in vocabs.values():  # the compiled kernels loaded, not counted
        _recognizer_times(vocab, values[:240])
    recognizer: dict[str, list[np.ndarray]] = {name: [] for name in DECODERS}
    pipeline: dict[str, list[np.ndarray]] = {name: [] for name in DECODERS}
    revisions: dict[str, int] = {}
    for _ in range(args.rounds):
        for name, vocab in vocabs.items():
            recognizer[name].append(_recognizer_times(vocab, values))
            times, revisions[name] = _pipeline_times(vocab, values, fps)
            pipeline[name].append(times)
    report: dict[str, object] = {
        "trial": args.trial,
        "frames": len(values),
        "rounds": args.rounds,
        "units": base.n_units,
    }
    for name in DECODERS:
        r = np.concatenate(recognizer[name]) * 1e6
        p = np.concatenate(pipeline[name]) * 1e6
        report[name] = {
            "recognizer_us_p50": round(float(np.median(r)), 1),
            "recognizer_us_p99": round(float(np.percentile(r, 99)), 1),
            "pipeline_us_p50": round(float(np.median(p)), 1),
            "pipeline_us_p99": round(float(np.percentile(p, 99)), 1),
            "decisions": int(r.size),
            "revise_events": revisions[name],
        }
    majority = report["majority"]
    assert isinstance(majority, dict)
    for name in DECODERS:
        entry = report[name]
        assert isinstance(entry, dict)
        entry["added_us_p50"] = round(entry["recognizer_us_p50"] - majority["recognizer_us_p50"], 1)
        entry["pipeline_added_us_p50"] = round(entry["pipeline_us_p50"] - majority["pipeline_us_p50"], 1)
        print(f"{name}: {entry}")
    harness.finish(args, report)


if __name__ == "__main__":
    main()
