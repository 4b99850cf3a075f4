"""The ``primitives`` command line: train, inspect, plot, evaluate, and its error handling."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from primitives.cli import main
from primitives.cli.description import Description, PrimitiveSummary, SubstructureSummary, UnitSummary
from primitives.data.io import write_csv_motion
from primitives.data.labels import read_labels
from primitives.data.synthetic import perform
from primitives.evaluation.report import CrossValidation, Evaluation, Fold, RangeScores, VocabularyScores
from primitives.evaluation.selection import take
from tests.conftest import write_amc

#: The keys of stream mode alone (``--stream``), and of segment mode alone.
STREAM_KEYS = RangeScores.__optional_keys__ - {"predict_ms_per_segment"}
SEGMENT_KEYS = frozenset({"predict_ms_per_segment"})


def assert_report(report: dict[str, object], kind: type, stream: bool) -> None:
    """``report`` has every key ``kind`` requires, no key it does not name, and its mode's keys."""
    keys = set(report)
    assert kind.__required_keys__ <= keys, f"missing {sorted(kind.__required_keys__ - keys)}"
    named = kind.__required_keys__ | kind.__optional_keys__
    assert keys <= named, f"keys the report types do not name: {sorted(keys - named)}"
    assert (STREAM_KEYS <= keys) == stream and not keys & (SEGMENT_KEYS if stream else STREAM_KEYS)


def labelled_csv(folder: Path, seed: int, name: str) -> Path:
    """A synthetic performance written as a joint-angle CSV, with its labels CSV."""
    p = perform(seed=seed)
    write_csv_motion(p.motion, folder / f"{name}.csv")
    labels = folder / f"{name}-labels.csv"
    rows = [f"{name}.csv,{label},{a + 1},{b}" for a, b, label, _, _ in p.actions]
    labels.write_text("file,label,start,end\n" + "\n".join(rows) + "\n")
    return labels


def test_train_inspect_plot_on_the_embedded_default(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "v.vocab"
    assert main(["train", "--out", str(out), "--quiet"]) == 0
    assert main(["inspect", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["channels"] == 20 and len(info["units"]) >= 8
    assert [s["name"] for s in info["substructures"]] == ["torso", "left_arm", "right_arm"]
    # Exactly the keys the inspect contract names, at every level.
    assert set(info) == Description.__required_keys__
    assert all(set(s) == SubstructureSummary.__required_keys__ for s in info["substructures"])
    assert all(set(u) == UnitSummary.__required_keys__ for u in info["units"])
    assert info["primitives"] and all(set(p) == PrimitiveSummary.__required_keys__ for p in info["primitives"])
    selection = info["clustering"]["selection"]
    split = "+split" if "k_split" in info["clustering"] else ""
    assert info["clustering"]["method"] + split == take(selection["scores"], selection["units"])
    assert info["unknown_calibration"] == "pooled"
    assert main(["inspect", str(out)]) == 0
    shown = capsys.readouterr().out
    assert "action units:" in shown and "novelty distance decided on rotations (threshold pooled)" in shown
    # Its reader gone (`primitives inspect v.vocab | head`), inspect stops quietly with the
    # status of a closed pipe, not as an internal error.
    command = [sys.executable, "-m", "primitives.cli", "inspect", str(out)]
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as child:
        assert child.stdout is not None and child.stderr is not None
        child.stdout.close()
        errors = child.stderr.read()
        status = child.wait(timeout=120)
    assert status == 141 and b"internal error" not in errors and b"Traceback" not in errors
    png = tmp_path / "v.png"
    assert main(["plot", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_evaluate_prints_the_contract_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    train_csv = labelled_csv(tmp_path, 0, "train")
    test_csv = labelled_csv(tmp_path, 9, "test")
    assert main(["evaluate", "--train", str(train_csv), "--test", str(test_csv), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"accuracy", "ari", "nmi", "n_units", "n_train", "n_test"} <= set(result)
    assert result["n_train"] == result["n_test"] == len(perform(seed=0).actions)
    assert result["accuracy"] > 0.6
    assert result["units"] == "derived" and 0 < result["hungarian_accuracy"] <= 1
    assert 0 < result["hungarian_accuracy_per_motion"] <= 1
    assert_report(result, Evaluation, stream=False)
    args = ["evaluate", "--train", str(train_csv), "--test", str(test_csv), "--stream", "--json"]
    assert main(args) == 0
    streamed = json.loads(capsys.readouterr().out)
    for key in ("accuracy_known", "unknown_recall", "latency_ms_p50", "latency_ms_p99"):
        assert key in streamed
    assert_report(streamed, Evaluation, stream=True)
    assert streamed["unknown_recall"] is None  # every test label occurs in training
    assert streamed["unknown_auroc"] is None and 0 <= streamed["false_unknown_rate"] < 0.2
    assert 0 < streamed["latency_ms_p50"] <= streamed["latency_ms_p99"]
    # The temporal segmentation metrics: the recognized runs against the true ones.
    assert 0 < streamed["edit_score"] <= 1 and 0 <= streamed["f1_at_50"] <= streamed["f1_at_10"] <= 1
    assert streamed["n_runs"] >= streamed["n_true_segments"] > 10
    assert streamed["decoder"] == "majority" and streamed["decoder_lag_s"] > 0
    # The duration decoder, its share a flag: its lag is bounded by the longest unit's share.
    args = [*args, "--decoder", "duration", "--duration-share", "0.5", "--max-decisions", "4"]
    assert main(args) == 0
    decoded = json.loads(capsys.readouterr().out)
    assert decoded["decoder"] == "duration" and decoded["n_runs"] <= streamed["n_runs"]
    assert 0 < decoded["decoder_lag_s"] <= 3 * 12 / 60  # 3 decisions of at most 12 frames at 60 fps
    # A saved vocabulary trained on the same CSV scores the test set as evaluate --train did.
    vocab = tmp_path / "v.vocab"
    assert main(["train", str(train_csv), "--out", str(vocab), "--quiet"]) == 0
    assert main(["evaluate", "--vocab", str(vocab), "--test", str(test_csv), "--json"]) == 0
    saved = json.loads(capsys.readouterr().out)
    assert saved["accuracy"] == result["accuracy"] and saved["n_test"] == result["n_test"]
    assert saved["units"] == "derived" and "hungarian_accuracy" not in saved
    assert "n_train" not in saved and "fit_seconds" not in saved  # nothing was trained
    assert_report(saved, VocabularyScores, stream=False)
    for wrong in (
        ["--vocab", str(vocab)],
        ["--cv", str(train_csv), "--test", str(test_csv)],
        ["--test", str(test_csv)],
    ):
        assert main(["evaluate", *wrong]) == 2
        assert "primitives evaluate: error:" in capsys.readouterr().err


def test_evaluate_cv_leaves_one_group_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows = []
    names = ("alice", "bob", "carol")
    for seed, name in enumerate(names):
        labels = labelled_csv(tmp_path, seed, name).read_text().splitlines()[1:]
        rows += [f"{row},{name}" for row in labels]
    both = tmp_path / "all.csv"
    both.write_text("file,label,start,end,performer\n" + "\n".join(rows) + "\n")
    assert main(["evaluate", "--cv", str(both), "--group-by", "performer", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [f["group"] for f in result["folds"]] == ["alice", "bob", "carol"] and result["n_groups"] == 3
    assert set(result) == CrossValidation.__required_keys__
    for fold in result["folds"]:
        assert_report(fold, Fold, stream=False)
    n = len(perform(seed=0).actions)
    assert all(f["n_test"] == n and f["n_train"] == 2 * n for f in result["folds"])
    assert result["mean"]["accuracy"] == pytest.approx(np.mean([f["accuracy"] for f in result["folds"]]))
    # Without a group column every file is a group: the same three groups here (the folds are
    # made from these groups, as above).
    assert [r.group for r in read_labels(both)] == [str(tmp_path / f"{name}.csv") for name in names for _ in range(n)]
    assert main(["evaluate", "--cv", str(both), "--group-by", "actor"]) == 2
    assert "no 'actor' column" in capsys.readouterr().err
    # The default --clustering auto chooses inside each fold, on its training groups only (nested).
    for fold in result["folds"]:
        scores = fold["clustering_scores"]
        assert list(scores) == ["sweep-prune", "ward", "sweep-prune+split", "ward+split"]
        assert fold["clustering_criterion"] == "accuracy" and list(fold["clustering_units"]) == list(scores)
        split = "+split" if fold["label_split"] == "on" else ""
        assert fold["clustering"] + split == take(scores, fold["clustering_units"])
        assert "clustering_fallback" not in fold
    # One group cannot be held out: the paper's method, and the user is told why.
    train_csv = tmp_path / "alice-labels.csv"
    assert main(["train", str(train_csv), "--out", str(tmp_path / "a.vocab")]) == 0
    said = capsys.readouterr().out
    assert "units: sweep-prune (auto could not choose:" in said and "needs at least 2, found 1" in said
    assert main(["evaluate", "--vocab", str(tmp_path / "a.vocab"), "--test", str(train_csv), "--json"]) == 0
    assert "needs at least 2, found 1" in json.loads(capsys.readouterr().out)["clustering_fallback"]


def test_trainer_options_come_from_the_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = capsys.readouterr().out
    for flag in ("--c-ctn", "--c-atn", "--n-neighbors", "--segmentation", "--phase-velocity-weight"):
        assert flag in text
    code = main(["train", "--out", str(tmp_path / "x.vocab"), "--n-neighbors", "0"])
    assert code == 2
    assert "invalid method settings" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("make", "message"),
    [
        ("truncated_amc", r"t\.amc, line \d+: frame 3 is incomplete"),
        ("missing_file", r"labels\.csv, line 2: motion file .*nowhere\.amc.* does not exist"),
        ("nan_csv", r"n\.csv, line 3: non-finite value"),
        ("bvh_missing_channel", r"b\.bvh, line 10: frame 1 has 2 values"),
    ],
)
def test_bad_input_is_one_clear_error_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make: str, message: str
) -> None:
    bones = [("root", 6), ("lhumerus", 3), ("lradius", 1)]
    if make == "truncated_amc":
        path = write_amc(tmp_path / "t.amc", np.zeros((3, 10)), bones)
        path.write_bytes(b"\r\n".join(path.read_bytes().splitlines()[:-1]))
        data = path
    elif make == "missing_file":
        data = tmp_path / "labels.csv"
        data.write_text("file,label\nnowhere.amc,wave\n")
    elif make == "nan_csv":
        data = tmp_path / "n.csv"
        data.write_text("arm rx,arm ry\n1,2\nnan,3\n")
    else:
        data = tmp_path / "b.bvh"
        data.write_text(
            "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n}\n"
            "MOTION\nFrames: 1\nFrame Time: 0.01\n1 2\n"
        )
    assert main(["train", str(data), "--out", str(tmp_path / "o.vocab"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.count("\n") == 1
    import re

    assert re.search(message, err), err


def test_corrupt_vocabulary_is_an_error_naming_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "corrupt.vocab"
    bad.write_bytes(b"PK\x03\x04 not really")
    assert main(["inspect", str(bad)]) == 2
    assert "corrupt.vocab" in capsys.readouterr().err


def test_train_keeps_the_groups_of_its_labels_csv(tmp_path: Path) -> None:
    from primitives.cli.commands import _load_training

    rows = []
    for seed, name in ((0, "alice"), (1, "bob")):
        labels = labelled_csv(tmp_path, seed, name).read_text().splitlines()[1:]
        rows += [f"{row},{name}" for row in labels]
    both = tmp_path / "all.csv"
    both.write_text("file,label,start,end,performer\n" + "\n".join(rows) + "\n")
    motions, ranges = _load_training([str(both), str(both)], "performer")
    assert len(motions) == 4 and ranges is not None
    assert {r.group for r in ranges} == {"alice", "bob"} and max(r.motion for r in ranges) == 3
    assert main(["train", str(both), "--group-by", "nothing", "--out", str(tmp_path / "x.vocab")]) == 2


def test_bad_vocabulary_files_of_every_kind_are_one_line_exit_2_for_every_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import gzip

    labels = labelled_csv(tmp_path, 3, "t")
    pickled = tmp_path / "pickled.vocab"
    with pickled.open("wb") as handle:
        np.savez(handle, x=np.array([{"a": 1}], dtype=object))
    kinds = {
        "empty": b"",
        "truncated": b"PK\x03\x04\x14\x00",
        "csv": b"a,b\n1,2\n",
        "gzip": gzip.compress(b"x"),
        "elf": b"\x7fELF" + bytes(40),
    }
    files = [pickled, tmp_path]  # a pickled array, a directory
    for name, raw in kinds.items():
        (tmp_path / f"{name}.vocab").write_bytes(raw)
        files.append(tmp_path / f"{name}.vocab")
    for path in files:
        for argv in (
            ["inspect", str(path)],
            ["evaluate", "--vocab", str(path), "--test", str(labels)],
            ["serve", "--vocab", str(path)],
        ):
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and str(path.name) in err and "Traceback" not in err, (argv, err)


def _recording_bvh(path: Path, seconds: float = 12.0, fps: float = 30.0) -> Path:
    """An unlabelled BVH as a capture system writes one: arm raises and reaches, with pauses between."""
    joints = ("LeftArm", "LeftForeArm", "RightArm", "RightForeArm", "Spine", "Neck")
    lines = ["HIERARCHY", "ROOT Hips", "{", "  OFFSET 0 0 0", "  CHANNELS 6 Xposition Yposition Zposition "
             "Zrotation Xrotation Yrotation"]  # fmt: skip
    for joint in joints:
        lines += [f"  JOINT {joint}", "  {", "    OFFSET 0 10 0", "    CHANNELS 3 Zrotation Xrotation Yrotation",
                  "    End Site", "    {", "      OFFSET 0 10 0", "    }", "  }"]  # fmt: skip
    n = int(seconds * fps)
    t = np.arange(n) / fps
    rng = np.random.default_rng(0)
    values = np.zeros((n, 6 + 3 * len(joints)))
    values[:, 1] = 90.0
    for k, start in enumerate(np.arange(0.0, seconds - 1.5, 1.5)):
        inside = (t >= start) & (t < start + 1.0)
        bump = np.sin(np.pi * (t[inside] - start)) ** 2  # moves, then rests: a velocity minimum
        joint = k % len(joints)
        values[inside, 6 + 3 * joint + k % 3] += (40 + 20 * rng.random()) * bump
    lines += ["}", "MOTION", f"Frames: {n}", f"Frame Time: {1 / fps:.7f}"]
    lines += [" ".join(f"{v:.4f}" for v in row) for row in values]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_one_unlabelled_recording_trains_with_no_other_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``primitives train walk.bvh --out v.vocab``: ``auto`` cuts a recording without labels at
    velocity minima and says so."""
    recording = _recording_bvh(tmp_path / "walk.bvh")
    assert main(["train", str(recording), "--out", str(tmp_path / "v.vocab")]) == 0
    out = capsys.readouterr().out
    assert "segments: velocity, chosen by auto (whole recordings without labels" in out
    assert main(["inspect", str(tmp_path / "v.vocab"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["segmentation"] == "velocity" and len(info["units"]) >= 2


@pytest.mark.parametrize("error", [KeyError("units"), ValueError("an internal check failed")])
def test_a_bug_is_reported_as_one_with_its_traceback_not_as_bad_input(
    error: Exception, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Only the project's own errors are the input's (one line, exit 2); anything else is a bug."""
    from primitives.cli import commands
    from primitives.data.synthetic import default_training_set
    from primitives.training.trainer import train

    motions, ranges = default_training_set()
    path = train(motions, ranges).save(tmp_path / "v.vocab")

    def broken(vocab: object) -> None:
        raise error

    monkeypatch.setattr(commands, "describe", broken)
    assert main(["inspect", str(path)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "internal error (a bug, not your input)" in err
    assert main(["inspect", str(tmp_path / "missing.vocab")]) == 2  # input errors stay one line
    assert "Traceback" not in capsys.readouterr().err


def test_the_commands_that_train_choose_the_decoder_unless_one_is_named() -> None:
    import argparse

    from clients.demo import demo_command
    from primitives.cli.commands import evaluate_command, recognizer_settings, train_command

    for command in (train_command, evaluate_command, demo_command):
        parser = argparse.ArgumentParser()
        command(parser)
        assert recognizer_settings(parser.parse_args([])).decoder == "auto", command.__name__
        named = recognizer_settings(parser.parse_args(["--decoder", "majority", "--min-decisions", "4"]))
        assert (named.decoder, named.min_decisions) == ("majority", 4)
        assert "default: auto" in " ".join(parser.format_help().split())
