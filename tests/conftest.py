"""Shared fixtures: the real motion capture beside the checkout, small generated motions."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from primitives.data.synthetic import default_training_set
from primitives.training.trainer import train
from primitives.vocab.vocabulary import Vocabulary

# MuJoCo picks its GL backend when it is first imported: offscreen, before any test imports it,
# so that a worker's render does not depend on which test imported mujoco first.
os.environ.setdefault("MUJOCO_GL", "egl")

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
CMU = MOCAP / "cmu_mocap6_exercises"
HDM05 = MOCAP / "hdm05_cut_subset"


def need(path: Path) -> Path:
    """Skip the calling test, saying why, when ``path`` (real data) is absent."""
    if not path.exists():
        pytest.skip(f"real motion capture not found at {path} (see shared/mocap/README.md)")
    return path


@pytest.fixture(scope="session")
def synthetic_vocab() -> Vocabulary:
    """The embedded default vocabulary, trained once per test run."""
    motions, ranges = default_training_set()
    return train(motions, ranges)


@pytest.fixture
def cmu() -> Path:
    return need(CMU)


@pytest.fixture
def hdm05() -> Path:
    return need(HDM05)


def write_amc(path: Path, frames: np.ndarray, bones: list[tuple[str, int]], crlf: bool = True) -> Path:
    """Write a small AMC file: ``frames`` (n, total dofs) over ``bones`` [(name, n_dofs)]."""
    nl = "\r\n" if crlf else "\n"
    lines = ["# generated for a test", ":FULLY-SPECIFIED", ":DEGREES"]
    for i, row in enumerate(frames, start=1):
        lines.append(str(i))
        col = 0
        for name, n in bones:
            lines.append(name + " " + " ".join(f"{v:.6f}" for v in row[col : col + n]))
            col += n
    path.write_bytes((nl.join(lines) + nl).encode("latin-1"))
    return path


@pytest.fixture(scope="session")
def cmu_vocab():  # type: ignore[no-untyped-def]
    """A vocabulary trained with the defaults on every CMU exercise frame (trained once)."""
    from primitives.data.loading import load_labeled
    from primitives.training.trainer import train

    data = load_labeled(need(CMU) / "segments.csv")
    return data, train(data.motions, data.ranges)
