"""The closed-loop demo, run as a new user would (faster than real time)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from primitives.vocab.vocabulary import Vocabulary


def test_demo_recognizes_the_performance_and_the_robot_follows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, synthetic_vocab: Vocabulary
) -> None:
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    from clients.demo import _default_vocab, default_vocab_path, run_demo

    # The cache holds the default vocabulary (the session's, trained the same way): the demo
    # reads it. Training it afresh is the next test's part.
    seen: list[str] = []
    path = default_vocab_path()
    path.parent.mkdir(parents=True)
    synthetic_vocab.save(path)
    _default_vocab(seen.append)
    assert seen == [f"vocabulary: {path} (cached)"]

    summary = run_demo(speed=4.0, out=tmp_path / "demo.png", quiet=True)
    assert summary["accuracy_within_window"] > 0.75, summary
    assert summary["accuracy"] > 0.5, summary
    # Labelled from the decoder's onsets rather than from the reports, frames are right more often.
    assert summary["frames_right_by_onset"] > summary["frames_right"], summary
    recognized = set(summary["recognized_sequence"])
    assert {"punch_left", "punch_right", "circle_right", "wave_right_high"} <= recognized
    assert summary["commands"] >= 10
    assert summary["tracking_error_deg_mean"] < 3.0
    # Against the performer: a figure at a lag, and no joint faster than the training motion's fastest.
    assert 0.0 < summary["imitation_rms_deg"] < 60.0 and 0.0 <= summary["imitation_lag_s"] <= 2.0
    assert 0.0 <= summary["imitation_within_10deg"] <= 1.0
    assert summary["peak_speed_ratio"] <= 1.1, summary
    assert summary["image"] == str(tmp_path / "demo.png")
    assert (tmp_path / "demo.png").read_bytes()[:4] == b"\x89PNG"
    assert summary["decoder"] == "majority"

    # Served with another decoder (demo --decoder ...): the hysteresis decoder's streaks report
    # fewer changes than the majority filter.
    from primitives.vocab.manifest import RecognizerSettings

    settings = RecognizerSettings(decoder="hysteresis", min_decisions=5)
    other = run_demo(speed=6.0, out=tmp_path / "other.png", quiet=True, recognizer=settings)
    assert other["decoder"] == "hysteresis"
    assert len(other["recognized_sequence"]) < len(summary["recognized_sequence"]), (other, summary)
    assert other["accuracy_within_window"] > 0.5, other


def test_the_demo_command_writes_its_image_without_any_setup(tmp_path: Path) -> None:
    # As a new user runs it: no MUJOCO_GL in the environment, a fresh cache, a new folder.
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    done = subprocess.run(
        [sys.executable, "-m", "primitives.cli", "demo", "--speed", "6"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "summary" in done.stdout and "not written" not in done.stdout, done.stdout[-1500:]
    assert (tmp_path / "demo.png").read_bytes()[:4] == b"\x89PNG"
    # It trained the default vocabulary and cached it for the next run.
    assert "trained on the synthetic performer" in done.stdout + done.stderr
    assert list((tmp_path / "cache" / "motion-primitives").glob("default-v*.vocab"))


def test_the_real_data_split_holds_with_a_relative_data_path(cmu: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # As typed in the README: `primitives demo --data ../shared/mocap`, from the checkout.
    import csv

    from clients.demo import split_trials

    monkeypatch.chdir(cmu.parents[1])
    train_csv, test_csv, held = split_trials(Path(cmu.parent.name))
    for path in (train_csv, test_csv):
        with path.open() as handle:
            files = {row["file"] for row in csv.DictReader(handle)}
        assert files and all(Path(f).is_absolute() and Path(f).exists() for f in files), files
    with test_csv.open() as handle:
        assert {Path(r["file"]).name for r in csv.DictReader(handle)} == {Path(held).name}


def test_demo_decoder_auto_is_chosen_on_the_training_data_not_served_as_auto() -> None:
    from clients.demo import _performance
    from primitives.vocab.manifest import RecognizerSettings

    vocab, motion, truth = _performance(None, lambda *_: None, RecognizerSettings(decoder="auto"))
    # The synthetic default has no held-out groups to score on: its durations decide.
    assert vocab.recognizer.decoder == "majority" and "auto could not choose" in vocab.recognizer.decoder_reason
    assert len(truth) == motion.n_frames
