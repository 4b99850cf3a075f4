"""msgpack on the wire: the only place messages are encoded and decoded."""

from __future__ import annotations

from typing import Any

import msgpack
from pydantic import BaseModel, ValidationError

from service.schemas import (
    MAX_BATCH,
    ActionEvent,
    BehaviorEvent,
    ErrorReport,
    Frame,
    FrameBatch,
    ImitationCommand,
    Reason,
    RobotState,
    Status,
)

__all__ = ["MAX_BATCH_PAYLOAD", "MAX_PAYLOAD", "CodecError", "decode", "encode", "parse", "split_batch", "validate"]

#: Largest payload accepted, bytes (a 512-channel frame is about 5 KB).
MAX_PAYLOAD = 64 * 1024
#: Largest frame batch accepted, bytes (each of its frames is held to the frame schema's limits).
MAX_BATCH_PAYLOAD = 1024 * 1024

_KINDS: dict[str, type[BaseModel]] = {
    "frame": Frame,
    "frames": FrameBatch,
    "action": ActionEvent,
    "behavior": BehaviorEvent,
    "command": ImitationCommand,
    "robot_state": RobotState,
    "error": ErrorReport,
    "status": Status,
}


class CodecError(ValueError):
    """A payload that is not a message: ``reason`` is ``too_large``, ``malformed`` or ``schema``."""

    def __init__(self, reason: Reason, detail: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


def encode(message: BaseModel) -> bytes:
    """A message as msgpack bytes (``bytes`` fields as msgpack bin)."""
    return msgpack.packb(message.model_dump(), use_bin_type=True)


def decode(payload: bytes, max_bytes: int = MAX_PAYLOAD) -> dict[str, Any]:
    """msgpack bytes to a plain mapping (not yet validated)."""
    if len(payload) > max_bytes:
        raise CodecError("too_large", f"payload of {len(payload)} bytes exceeds {max_bytes}")
    try:
        # The limits bound nesting sizes; the payload limit bounds the total. A status lists
        # one map entry per performer, so maps may hold thousands of keys.
        obj = msgpack.unpackb(payload, raw=False, strict_map_key=True, max_array_len=4096, max_map_len=4096)
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError, TypeError) as error:
        raise CodecError("malformed", f"not msgpack ({type(error).__name__})") from None
    if not isinstance(obj, dict):
        raise CodecError("schema", f"expected a map, got {type(obj).__name__}")
    return obj


def parse(payload: bytes, expect: type[BaseModel] | None = None, max_bytes: int = MAX_PAYLOAD) -> BaseModel:
    """Decode and validate one message (of type ``expect`` when given).

    The schema is strict: ``v`` and ``kind`` are required, and no value is converted (a number
    sent as a string or a boolean is refused); integers are accepted where floats are expected.
    """
    return validate(decode(payload, max_bytes), expect)


def validate(obj: dict[str, Any], expect: type[BaseModel] | None = None) -> BaseModel:
    """Validate one decoded message (of type ``expect`` when given), as :func:`parse` does."""
    for name in ("v", "kind"):
        if name not in obj:
            raise CodecError("schema", f"{name}: field required")
    kind = obj.get("kind")
    model = expect if expect is not None else (_KINDS.get(kind) if isinstance(kind, str) else None)
    if model is None:
        raise CodecError("schema", f"unknown message kind {kind!r}")
    try:
        # Strict: a number sent as a string or a boolean is refused, not converted.
        return model.model_validate(obj, strict=True)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ()))
        reason: Reason = "non_finite" if "finite" in str(first.get("msg", "")) else "schema"
        raise CodecError(reason, f"{where}: {first.get('msg')}") from None


def split_batch(payload: bytes, max_bytes: int = MAX_BATCH_PAYLOAD) -> list[tuple[str | None, dict[str, Any]]]:
    """A :class:`~service.schemas.FrameBatch` as its frames, each with the performer it names.

    Only the envelope is checked here; each frame is returned as its decoded map, to be
    validated (:func:`validate`) like one that came on its own, so that a bad frame is refused
    alone. The performer is ``None`` where the frame names none or is not a map (it is then
    refused by the caller).

    Raises
    ------
    CodecError
        The payload is too large, not msgpack, or not a batch of at most ``MAX_BATCH`` frames.
    """
    if len(payload) > max_bytes:
        raise CodecError("too_large", f"batch of {len(payload)} bytes exceeds {max_bytes}")
    try:
        obj = msgpack.unpackb(payload, raw=False, strict_map_key=True, max_array_len=MAX_BATCH, max_map_len=4096)
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError, TypeError) as error:
        raise CodecError("malformed", f"not msgpack ({type(error).__name__})") from None
    if not isinstance(obj, dict) or obj.get("kind") != "frames" or type(obj.get("v")) is not int or obj["v"] != 2:
        raise CodecError("schema", "expected a frame batch (v 2, kind 'frames')")
    frames = obj.get("frames")
    if not isinstance(frames, list) or not frames or set(obj) != {"v", "kind", "frames"}:
        raise CodecError("schema", f"frames: a list of 1 to {MAX_BATCH} frames, and no other field")
    out: list[tuple[str | None, dict[str, Any]]] = []
    for frame in frames:
        if not isinstance(frame, dict):
            out.append((None, {}))
            continue
        performer = frame.get("performer")
        out.append((performer if isinstance(performer, str) else None, frame))
    return out
