"""Training on all of the CMU exercises end to end: wall time and peak memory.

Reading the four AMC files, features, windows, ST-Isomap per substructure, units, primitives
and behaviors, the decoder's choice, and writing the vocabulary file, with the settings
``primitives train`` takes by default (``--decoder auto``) and one BLAS thread.
The targets: under 2 minutes on this 2-core machine, and under 30 s (speed and scale).

    python bench/train_time.py [--traced] [--json]

Peak memory is the process's resident peak. ``--traced`` also traces numpy's allocations
(``tracemalloc``), which slows the Python-level parts of training two- to threefold, so its
times are not the training's.
"""

from __future__ import annotations

import resource
import tempfile
import time
import tracemalloc
from pathlib import Path

from bench import harness
from bench.common import cmu_dir, need, single_thread

single_thread()

from primitives.cli.commands import COMMAND_DEFAULTS  # noqa: E402
from primitives.data.loading import load_labeled  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.manifest import RecognizerSettings  # noqa: E402


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--traced", action="store_true", help="also trace allocations (slows training)")
    args = harness.parse(parser)
    if args.traced:
        tracemalloc.start()
    t0 = time.perf_counter()
    data = load_labeled(need(cmu_dir()) / "segments.csv")
    t_read = time.perf_counter()
    stages: dict[str, float] = {}
    since, current = [time.perf_counter()], [""]

    def progress(stage: str, fraction: float) -> None:
        name = stage.split()[0]
        if name != current[0]:
            now = time.perf_counter()
            if current[0]:
                stages[current[0]] = stages.get(current[0], 0.0) + now - since[0]
            since[0], current[0] = now, name

    recognizer = RecognizerSettings.model_validate(COMMAND_DEFAULTS)
    vocab = train(data.motions, data.ranges, progress=progress, recognizer=recognizer)
    now = time.perf_counter()
    stages[current[0]] = stages.get(current[0], 0.0) + now - since[0]
    with tempfile.TemporaryDirectory() as folder:
        path = vocab.save(Path(folder) / "cmu.vocab")
        size = path.stat().st_size
    t_end = time.perf_counter()
    peak_traced = tracemalloc.get_traced_memory()[1] / 2**20 if args.traced else None
    peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"CMU exercises: {sum(m.n_frames for m in data.motions)} frames in {len(data.motions)} trials")
    print(f"read {t_read - t0:.1f} s, train {now - t_read:.1f} s, save {t_end - now:.1f} s, total {t_end - t0:.1f} s")
    print("stages: " + ", ".join(f"{k} {v:.1f} s" for k, v in stages.items()))
    print(
        f"{vocab.manifest.n_points} points, {vocab.n_units} units, {len(vocab.primitives)} primitives, "
        f"{sum(b.coherent for b in vocab.behaviors)} behaviors, the {vocab.recognizer.decoder} decoder; "
        f"file {size / 1e6:.1f} MB"
    )
    traced = f"{peak_traced:.0f} MB traced (numpy), " if peak_traced is not None else ""
    print(f"peak memory: {traced}{peak_rss:.0f} MB resident")
    verdicts = "; ".join(f"under {limit} s -> {'met' if t_end - t0 < limit else 'NOT met'}" for limit in (120, 30))
    print(f"targets: {verdicts}")
    report = {
        "seconds": t_end - t0,
        "read_s": t_read - t0,
        "train_s": now - t_read,
        "stages_s": stages,
        "peak_mb": peak_rss,
        "peak_traced_mb": peak_traced,
        "n_points": vocab.manifest.n_points,
        "n_units": vocab.n_units,
        "file_mb": size / 1e6,
        "decoder": vocab.recognizer.decoder,
    }
    harness.finish(args, report)


if __name__ == "__main__":
    main()
