"""The vocabulary file: everything the online service needs, in one versioned file.

A vocabulary file is a NumPy ``.npz`` archive written with ``allow_pickle=False`` semantics:
numeric arrays, plus ``__manifest__`` (the UTF-8 JSON manifest, validated with pydantic on load)
and ``__checksum__`` (SHA-256 over the manifest and every array's name, dtype, shape and bytes).
Nothing in it is a pickle. Loading refuses, with an error naming the file: a missing or
unreadable file, a damaged archive, a manifest that does not validate, a format version newer
than this code or older than it, and any change to manifest or arrays (checksum mismatch).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from primitives.errors import VocabularyError
from primitives.vocab.manifest import FORMAT_NAME, FORMAT_VERSION, TRAINING_VERSION, Manifest

__all__ = ["checksum", "load_arrays", "save_arrays"]

_MANIFEST_KEY = "__manifest__"
_CHECKSUM_KEY = "__checksum__"


_ZIP_MAGIC = b"PK\x03\x04"
_MAGICS = (
    (b"\x93NUMPY", "a single NumPy array (.npy)"),
    (b"\x1f\x8b", "gzip data"),
    (b"\x89PNG", "a PNG image"),
    (b"\x7fELF", "an executable (ELF)"),
    (b"%PDF", "a PDF document"),
    (b"\x80", "a Python pickle"),
    (b"SQLite format 3", "an SQLite database"),
)


def _looks_like(raw: bytes) -> str:
    """What a file that is not a zip archive seems to be, for the error message."""
    if not raw:
        return "the file is empty"
    for magic, what in _MAGICS:
        if raw.startswith(magic):
            return f"the file is {what}"
    if len(raw) > 262 and raw[257:262] == b"ustar":
        return "the file is a tar archive"
    head = raw[:512]
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        return f"the file starts with bytes {raw[:8]!r}"
    stripped = text.lstrip()
    if stripped.startswith(("{", "[")):
        return "the file is text (JSON?)"
    return "the file is text"


def checksum(manifest_bytes: bytes, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 (hex) over the manifest bytes and every array's name, dtype, shape and bytes."""
    digest = hashlib.sha256()
    digest.update(manifest_bytes)
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(name.encode())
        digest.update(str(array.dtype.str).encode())
        digest.update(str(array.shape).encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def save_arrays(path: str | Path, manifest: Manifest, arrays: dict[str, np.ndarray]) -> Path:
    """Write a vocabulary file (atomically: a temporary file, then a rename).

    Parameters
    ----------
    path : str or Path
    manifest : Manifest
    arrays : dict of str to ndarray
        Numeric arrays only (no object dtype).
    """
    path = Path(path)
    for name, array in arrays.items():
        if name.startswith("__"):
            raise ValueError(f"array name {name!r} is reserved")
        if np.asarray(array).dtype.hasobject:
            raise ValueError(f"array {name!r} has object dtype; vocabulary files hold numbers only")
    manifest_bytes = manifest.model_dump_json().encode("utf-8")
    payload = {name: np.ascontiguousarray(a) for name, a in arrays.items()}
    digest = checksum(manifest_bytes, {n: payload[n] for n in arrays})
    payload[_MANIFEST_KEY] = np.frombuffer(manifest_bytes, dtype=np.uint8)
    payload[_CHECKSUM_KEY] = np.frombuffer(digest.encode("ascii"), dtype=np.uint8)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as handle:
        np.savez_compressed(handle, **payload)  # type: ignore[arg-type]
    tmp.replace(path)
    return path


def load_arrays(path: str | Path) -> tuple[Manifest, dict[str, np.ndarray]]:
    """Read and verify a vocabulary file.

    Raises
    ------
    VocabularyError
        Naming the file, for every way the file can be wrong.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise VocabularyError(path, f"cannot be read ({error.strerror})") from None
    if not raw.startswith(_ZIP_MAGIC):
        raise VocabularyError(path, f"not a vocabulary file: {_looks_like(raw)}, not an .npz (zip) archive")
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except ValueError as error:
        if "allow_pickle" in str(error):
            raise VocabularyError(path, "holds pickled (object) arrays, which are never loaded") from None
        raise VocabularyError(path, f"not a readable vocabulary file ({error})") from None
    except (zipfile.BadZipFile, OSError, EOFError, KeyError) as error:
        raise VocabularyError(path, f"not a readable vocabulary file ({error})") from None
    except Exception as error:  # zlib.error and friends on damaged members
        raise VocabularyError(path, f"damaged vocabulary file ({type(error).__name__}: {error})") from None
    if _MANIFEST_KEY not in arrays or _CHECKSUM_KEY not in arrays:
        raise VocabularyError(path, "not a vocabulary file (no manifest or checksum)")
    manifest_bytes = arrays.pop(_MANIFEST_KEY).tobytes()
    stored = arrays.pop(_CHECKSUM_KEY).tobytes().decode("ascii", errors="replace")
    try:
        header = json.loads(manifest_bytes.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise VocabularyError(path, f"manifest is not JSON ({error})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise VocabularyError(path, "not a vocabulary file (wrong format name)")
    version = header.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise VocabularyError(path, f"format version {version} is newer than this program reads ({FORMAT_VERSION})")
    if version < FORMAT_VERSION:
        raise VocabularyError(
            path, f"format version {version} is older than this program reads ({FORMAT_VERSION}): train it again"
        )
    training = header.get("training_version", 1)
    if not isinstance(training, int) or training > TRAINING_VERSION:
        raise VocabularyError(
            path, f"training settings version {training} is newer than this program reads ({TRAINING_VERSION})"
        )
    if checksum(manifest_bytes, arrays) != stored:
        raise VocabularyError(path, "checksum mismatch: the file was changed or damaged")
    try:
        manifest = Manifest.model_validate(header)
    except ValidationError as error:
        raise VocabularyError(path, f"invalid manifest: {error}") from None
    return manifest, arrays
