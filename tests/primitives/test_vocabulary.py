"""The vocabulary file: round trip, bit-identical projections, every corruption detected."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from primitives.data.synthetic import perform
from primitives.errors import VocabularyError
from primitives.recognize.recognizer import classify_segment
from primitives.training.trainer import TrainerConfig, train
from primitives.vocab.manifest import TRAINING_VERSION
from primitives.vocab.vocabulary import Vocabulary


@pytest.fixture(scope="module")
def vocab() -> Vocabulary:
    p = perform(seed=0)
    return train([p.motion], p.ranges(), TrainerConfig(segmentation="labels"))


def test_saved_and_loaded_projections_are_bit_identical(vocab: Vocabulary, tmp_path: Path) -> None:
    path = vocab.save(tmp_path / "v.vocab")
    back = Vocabulary.load(path)
    test = perform(seed=5).motion.values[:200]
    for a, b in zip(vocab.substructures, back.substructures, strict=True):
        x = a.reduce(np.random.default_rng(0).normal(size=(3, a.pca_mean.size)))
        assert np.array_equal(a.projector.project(x)[0], b.projector.project(x)[0])
    da, db = classify_segment(vocab, test), classify_segment(back, test)
    assert da.label == db.label and np.array_equal(da.embedding, db.embedding)
    assert back.manifest == vocab.manifest


def _members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist()}


def _rewrite(path: Path, members: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)


def test_a_flipped_byte_is_detected(vocab: Vocabulary, tmp_path: Path) -> None:
    path = vocab.save(tmp_path / "v.vocab")
    raw = bytearray(path.read_bytes())
    for offset in (len(raw) // 3, len(raw) // 2, len(raw) - 30):
        damaged = raw.copy()
        damaged[offset] ^= 0x40
        bad = tmp_path / f"bad{offset}.vocab"
        bad.write_bytes(bytes(damaged))
        with pytest.raises(VocabularyError, match=f"bad{offset}.vocab"):
            Vocabulary.load(bad)


def test_tampered_array_fails_the_checksum(vocab: Vocabulary, tmp_path: Path) -> None:
    path = vocab.save(tmp_path / "v.vocab")
    members = _members(path)
    with np.load(path) as archive:
        units = archive["points/units"].copy()
    units[0] = (units[0] + 1) % vocab.n_units
    import io

    buffer = io.BytesIO()
    np.save(buffer, units)
    members["points/units.npy"] = buffer.getvalue()
    _rewrite(path, members)
    with pytest.raises(VocabularyError, match="checksum mismatch"):
        Vocabulary.load(path)


def test_newer_version_truncated_and_foreign_files(vocab: Vocabulary, tmp_path: Path) -> None:
    path = vocab.save(tmp_path / "v.vocab")
    members = _members(path)
    import io

    manifest = json.loads(np.load(io.BytesIO(members["__manifest__.npy"])).tobytes())
    manifest["format_version"] = 99
    buffer = io.BytesIO()
    np.save(buffer, np.frombuffer(json.dumps(manifest).encode(), dtype=np.uint8))
    newer = tmp_path / "newer.vocab"
    _rewrite(newer, {**members, "__manifest__.npy": buffer.getvalue()})
    with pytest.raises(VocabularyError, match=r"newer\.vocab: format version 99 is newer"):
        Vocabulary.load(newer)
    truncated = tmp_path / "truncated.vocab"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(VocabularyError, match=r"truncated\.vocab: not a readable vocabulary file"):
        Vocabulary.load(truncated)
    foreign = tmp_path / "foreign.vocab"
    with foreign.open("wb") as handle:
        np.savez(handle, a=np.zeros(3))
    with pytest.raises(VocabularyError, match="no manifest"):
        Vocabulary.load(foreign)
    with pytest.raises(VocabularyError, match=r"missing\.vocab: cannot be read"):
        Vocabulary.load(tmp_path / "missing.vocab")


def test_pickles_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "pickle.vocab"
    with path.open("wb") as handle:
        np.savez(handle, __manifest__=np.array([{"format": "motion-primitives-vocabulary"}], dtype=object))
    with pytest.raises(VocabularyError, match=r"pickle\.vocab: holds pickled \(object\) arrays, which are never"):
        Vocabulary.load(path)


def test_files_of_other_kinds_say_what_they_are(tmp_path: Path) -> None:
    import gzip
    import io
    import tarfile

    tar = io.BytesIO()
    with tarfile.open(fileobj=tar, mode="w") as archive:
        member = tarfile.TarInfo("x")
        member.size = 3
        archive.addfile(member, io.BytesIO(b"abc"))
    npy = io.BytesIO()
    np.save(npy, np.arange(10))
    cases = {
        "empty": (b"", "the file is empty"),
        "csv": (b"a,b\n1,2\n", "the file is text"),
        "json": (b'{"format": 1}', r"the file is text \(JSON\?\)"),
        "png": (b"\x89PNG\r\n\x1a\n" + bytes(64), "a PNG image"),
        "elf": (b"\x7fELF" + bytes(64), r"an executable \(ELF\)"),
        "gz": (gzip.compress(b"hello"), "gzip data"),
        "tar": (tar.getvalue(), "a tar archive"),
        "npy": (npy.getvalue(), r"a single NumPy array \(\.npy\)"),
        "random": (bytes([7, 187, 141, 72, 168, 153, 252, 23]) * 100, "starts with bytes"),
    }
    for name, (raw, what) in cases.items():
        path = tmp_path / f"{name}.vocab"
        path.write_bytes(raw)
        with pytest.raises(VocabularyError, match=rf"{name}\.vocab: not a vocabulary file: .*{what}.*not an \.npz"):
            Vocabulary.load(path)
    (tmp_path / "dir.vocab").mkdir()
    with pytest.raises(VocabularyError, match=r"dir\.vocab: cannot be read"):
        Vocabulary.load(tmp_path / "dir.vocab")


def _with_manifest(vocab: Vocabulary, path: Path, change: dict[str, object]) -> Path:
    """``vocab`` saved to ``path`` with manifest fields replaced, its checksum made valid again."""
    import io

    from primitives.vocab.file import checksum

    manifest = json.loads(vocab.manifest.model_dump_json()) | change
    members = _members(vocab.save(path))
    with np.load(path) as archive:
        arrays = {n: archive[n] for n in archive.files if not n.startswith("__")}
    raw = json.dumps(manifest).encode()
    digest = checksum(raw, arrays)
    for key, payload in (("__manifest__.npy", raw), ("__checksum__.npy", digest.encode())):
        buffer = io.BytesIO()
        np.save(buffer, np.frombuffer(payload, dtype=np.uint8))
        members[key] = buffer.getvalue()
    _rewrite(path, members)
    return path


def test_an_older_format_asks_to_train_again(vocab: Vocabulary, tmp_path: Path) -> None:
    older = _with_manifest(vocab, tmp_path / "older.vocab", {"format_version": 1})
    with pytest.raises(VocabularyError, match=r"older\.vocab: format version 1 is older .*train it again"):
        Vocabulary.load(older)
    # The helper itself makes loadable files: the same path without a change loads.
    assert Vocabulary.load(_with_manifest(vocab, tmp_path / "same.vocab", {})).manifest == vocab.manifest


def test_manifest_values_out_of_bounds_are_refused_on_load(vocab: Vocabulary, tmp_path: Path) -> None:
    changes = ({"window_frames": 10**9}, {"window_frames": 10**5}, {"n_points": 10**12}, {"fps": -1.0})
    for change in (*changes, {"segmentation": "other"}):
        bad = _with_manifest(vocab, tmp_path / "bad.vocab", change)
        with pytest.raises(VocabularyError, match=r"bad\.vocab: invalid manifest"):
            Vocabulary.load(bad)


def test_the_manifest_is_typed_throughout(vocab: Vocabulary) -> None:
    """No free-form dicts: every part of the manifest is a model, a list or a plain value."""
    from pydantic import BaseModel

    from primitives.training.config import TrainerConfig
    from primitives.vocab.manifest import Manifest, RecognizerSettings

    m = vocab.manifest
    assert isinstance(m.training, TrainerConfig) and isinstance(m.recognizer, RecognizerSettings)
    assert m.training.c_atn is not None and m.training.nontrivial_window is not None  # resolved
    assert m.stream_unknown_distance is not None and vocab.stream is not None  # segments: stream windows
    assert vocab.primitives and set(vocab.primitives) <= {u.id for u in m.units}
    assert all(isinstance(b, BaseModel) for b in m.behaviors) and m.behavior_history
    assert "extra" not in Manifest.model_fields and "trainer" not in Manifest.model_fields
    with pytest.raises(ValueError):
        Manifest.model_validate(json.loads(m.model_dump_json()) | {"extra": {}})


def test_the_training_settings_of_a_file_written_today_keep_loading(vocab: Vocabulary, tmp_path: Path) -> None:
    """Within one training settings version a trainer setting may come or go: today's recorded
    settings (a fixture) load with a setting the trainer no longer knows and one it gained since."""
    today = json.loads((Path(__file__).parent / "data" / "training-settings-2026-12-23.json").read_text())
    gone = sorted(today)[0]
    written = {k: v for k, v in today.items() if k != gone} | {"a_setting_removed_since": 3}
    loaded = Vocabulary.load(_with_manifest(vocab, tmp_path / "today.vocab", {"training": written}))
    recorded = json.loads(loaded.manifest.training.model_dump_json())
    assert {k: recorded[k] for k in today if k != gone} == {k: v for k, v in today.items() if k != gone}
    defaults = json.loads(TrainerConfig().model_dump_json())
    gained = set(recorded) - set(today) | {gone}  # settings the trainer gained since: their defaults
    assert {k: recorded[k] for k in gained} == {k: defaults[k] for k in gained}
    assert loaded.manifest.training_version == 1
    newer = _with_manifest(vocab, tmp_path / "newer.vocab", {"training_version": TRAINING_VERSION + 1})
    with pytest.raises(VocabularyError, match=rf"training settings version {TRAINING_VERSION + 1} is newer"):
        Vocabulary.load(newer)
