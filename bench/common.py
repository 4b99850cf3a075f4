"""Shared helpers of the benchmarks: the data folders, label CSV splits, thread settings, nested splits."""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from bench.harness import MOCAP_ENV, mocap

if TYPE_CHECKING:  # numpy is imported only after single_thread()
    import numpy as np

    from primitives.data.loading import LabeledData


def cmu_dir() -> Path:
    """The CMU exercises folder of the motion capture (:func:`bench.harness.mocap`)."""
    return mocap() / "cmu_mocap6_exercises"


def hdm05_dir() -> Path:
    """The HDM05 cut clips folder of the motion capture (:func:`bench.harness.mocap`)."""
    return mocap() / "hdm05_cut_subset"


def single_thread() -> None:
    """One BLAS thread: what the service runs with (see README, "Numerics")."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass


#: The values of ``--clustering`` (``TrainerConfig.clustering``), the trainer's default first.
CLUSTERINGS = ("auto", "sweep-prune", "kmeans", "ward")


def add_clustering_option(parser: argparse.ArgumentParser, what: str = "the action units") -> None:
    """``--clustering``: how the bench derives ``what``; the trainer's default when not given."""
    parser.add_argument(
        "--clustering",
        choices=CLUSTERINGS,
        default=CLUSTERINGS[0],
        help=f"how {what} are derived (default: {CLUSTERINGS[0]}, the trainer's)",
    )


def figure(report: Mapping[str, object], key: str) -> float:
    """A numeric figure of an evaluation report (``primitives evaluate``'s keys), NaN where it is ``None``."""
    value = report[key]
    if value is None:
        return math.nan
    if not isinstance(value, int | float):
        raise TypeError(f"{key} is not a number: {value!r}")
    return float(value)


def frame_labels(test: LabeledData) -> np.ndarray:
    """The true label of every frame of a one-motion test set ("" where no range covers it)."""
    import numpy as np

    truth = np.full(test.motions[0].n_frames, "", dtype=object)
    for r in test.ranges:
        truth[r.start : r.stop] = r.label
    return truth


def need(path: Path) -> Path:
    """``path``, or the benchmark ends with a message saying where the data was looked for."""
    if not path.exists():
        sys.exit(
            f"real motion capture not found at {path} (see shared/mocap/README.md; "
            f"give its folder with --mocap DIR or ${MOCAP_ENV})"
        )
    return path


def cmu_rows() -> list[dict[str, str]]:
    with (need(cmu_dir()) / "segments.csv").open(encoding="latin-1") as handle:
        return list(csv.DictReader(handle))


def write_split(rows: list[dict[str, str]], folder: Path, name: str) -> Path:
    """A labels CSV with absolute paths into the CMU folder."""
    path = folder / f"{name}.csv"
    with path.open("w") as handle:
        handle.write("file,label,start,end\n")
        for r in rows:
            handle.write(f"{cmu_dir() / r['file']},{r['label']},{r['start']},{r['end']}\n")
    return path


def cmu_folds(trials: list[str] | None = None) -> list[tuple[str, Path, Path]]:
    """Leave-one-trial-out splits of the CMU exercises as (trial, train CSV, test CSV)."""
    rows = cmu_rows()
    names = trials or sorted({r["file"] for r in rows})
    folder = Path(tempfile.mkdtemp(prefix="cmu-folds-"))
    out = []
    for trial in names:
        stem = Path(trial).stem
        train = write_split([r for r in rows if r["file"] != trial and r["file"] in names], folder, f"train-{stem}")
        test = write_split([r for r in rows if r["file"] == trial], folder, f"test-{stem}")
        out.append((stem, train, test))
    return out


def cmu_class_folds(classes: list[str]) -> list[tuple[str, str, Path, Path]]:
    """Leave one trial *and* one class out: (held-out class, trial, train CSV, test CSV).

    For each class and each trial that holds it, training is the other trials without that
    class; the test is the whole trial, so the class's frames there are unseen motion.
    """
    rows = cmu_rows()
    trials = sorted({r["file"] for r in rows})
    folder = Path(tempfile.mkdtemp(prefix="cmu-unknown-"))
    out = []
    for held in classes:
        for trial in trials:
            if not any(r["file"] == trial and r["label"] == held for r in rows):
                continue
            stem = Path(trial).stem
            train = write_split(
                [r for r in rows if r["file"] != trial and r["label"] != held], folder, f"train-{held}-{stem}"
            )
            test = write_split([r for r in rows if r["file"] == trial], folder, f"test-{held}-{stem}")
            out.append((held, stem, train, test))
    return out


def nested_splits(
    data: LabeledData,
) -> Iterator[tuple[str, LabeledData, LabeledData, list[tuple[LabeledData, LabeledData]]]]:
    """Nested leave-one-group-out: (held-out group, outer train, outer test, inner (train, test) splits).

    The inner splits leave out each of the outer training set's groups in turn, so a choice made
    on them never sees the held-out group.
    """
    for held_out in data.groups:
        outer_train, outer_test = data.split(held_out)
        yield held_out, outer_train, outer_test, [outer_train.split(g) for g in data.groups if g != held_out]
