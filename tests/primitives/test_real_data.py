"""The method on real motion capture (../shared/mocap): HDM05 segments, the CMU exercises.

Thresholds sit below the figures measured with ``python bench/real_data.py`` (README) so that
the tests guard the behaviour without hard-coding a result.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from primitives.cli import main
from primitives.evaluation.contract import unit_agreement
from primitives.evaluation.metrics import adjusted_rand_index
from primitives.training.trainer import TrainerConfig, train
from primitives.units.clustering import kmeans

pytestmark = pytest.mark.mocap


def test_hdm05_new_actors_are_recognized(hdm05: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["evaluate", "--train", str(hdm05 / "train.csv"), "--test", str(hdm05 / "test.csv"), "--json"]
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["n_train"] == 57 and result["n_test"] == 38
    assert result["accuracy"] >= 0.85
    assert result["ari"] > 0.55 and result["n_units"] >= 8


@pytest.mark.slow  # trains on all four CMU trials (over 2 min on a slow day): python -m pytest -m slow
def test_cmu_units_agree_with_labels_better_with_st_isomap(cmu_vocab) -> None:  # type: ignore[no-untyped-def]
    # The paper's central claim, on every CMU exercise frame.
    data, st = cmu_vocab
    plain_isomap = TrainerConfig(c_ctn=1, c_atn=1, nontrivial_window=0, n_neighbors=7, behavior_iterations=0)
    plain = train(data.motions, data.ranges, plain_isomap)
    raw = np.mean(
        [
            adjusted_rand_index(st.points.labels, kmeans(st.runtime.training.points, len(st.manifest.labels), seed=s))
            for s in range(3)
        ]
    )
    st_ari, plain_ari = unit_agreement(st)["ari"], unit_agreement(plain)["ari"]
    assert st_ari > plain_ari + 0.15
    assert st_ari > raw


def test_cmu_stream_of_an_unseen_trial(cmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows = (cmu / "segments.csv").read_text().splitlines()
    header, body = rows[0], rows[1:]
    (tmp_path / "train.csv").write_text(
        "\n".join([header] + [f"{cmu}/{r}" for r in body if not r.startswith("amc/13_29")]) + "\n"
    )
    (tmp_path / "test.csv").write_text(
        "\n".join([header] + [f"{cmu}/{r}" for r in body if r.startswith("amc/13_29")]) + "\n"
    )
    args = [
        "evaluate",
        "--train",
        str(tmp_path / "train.csv"),
        "--test",
        str(tmp_path / "test.csv"),
        "--stream",
        "--json",
    ]
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["n_test_frames"] == 4592
    assert result["accuracy_known"] > 0.5
    assert result["latency_ms_p50"] < 5.0
