"""Malformed frames of every kind, each with the rejection reason the service must give it.

For testing a deployment (and used by the test suite and ``bench/soak.py``): every message of
:func:`hostile_messages` is something a careless or hostile network sends, published on a
performer's frame key; :attr:`Hostile.reason` is how the service must count it. Nothing here
may end as an ``internal`` error.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import msgpack
import numpy as np

from service.codec import MAX_PAYLOAD, encode
from service.schemas import MAX_CHANNELS, Frame, layout_id

__all__ = ["KINDS", "Hostile", "hostile_messages"]


@dataclass(frozen=True)
class Hostile:
    """One bad message: its kind, the performer id of its key, the payload, and the reason it must get."""

    kind: str
    performer: str
    payload: bytes
    reason: str


def _frame(performer: str, seq: int, values: list[float], layout: str, **extra: object) -> dict[str, object]:
    fields = {"v": 2, "kind": "frame", "performer": performer, "seq": seq, "t": seq / 120.0, "values": values}
    return fields | {"layout": layout} | extra


def _pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def _messages(kind: str, performer: str, channels: list[str], rng: np.random.Generator, i: int) -> bytes:
    n = len(channels)
    lid = layout_id(channels)
    values = rng.normal(0, 30, n).tolist()
    good = _frame(performer, i, values, lid)
    payloads = {
        # 0xc1 is the one byte msgpack never uses: random bytes after it are never a message by chance.
        "random_bytes": lambda: b"\xc1" + rng.bytes(int(rng.integers(1, 300))),
        "random_long": lambda: b"\xc1" + rng.bytes(int(rng.integers(1_000, 60_000))),
        "truncated": lambda: _pack(good)[: int(rng.integers(1, len(_pack(good)) - 1))],
        "not_a_map": lambda: _pack([1, 2, 3]),
        "scalar": lambda: _pack(int(rng.integers(0, 2**31))),
        "no_version": lambda: _pack({k: v for k, v in good.items() if k != "v"}),
        "no_kind": lambda: _pack({k: v for k, v in good.items() if k != "kind"}),
        "wrong_version": lambda: _pack(good | {"v": 3}),
        "float_version": lambda: _pack(good | {"v": 2.0}),
        "float_seq": lambda: _pack(good | {"seq": float(i)}),
        "wrong_kind": lambda: _pack(good | {"kind": "action"}),
        "unknown_kind": lambda: _pack(good | {"kind": "exploit"}),
        "no_performer": lambda: _pack({k: v for k, v in good.items() if k != "performer"}),
        "other_performer": lambda: _pack(good | {"performer": "somebody-else"}),
        "negative_seq": lambda: _pack(good | {"seq": -1}),
        "huge_seq": lambda: _pack(good | {"seq": 2**64 - 1}),
        "string_seq": lambda: _pack(good | {"seq": str(i)}),
        "bool_time": lambda: _pack(good | {"t": True}),
        "negative_time": lambda: _pack(good | {"t": -5.0}),
        "no_values": lambda: _pack(good | {"values": []}),
        "nan": lambda: _pack(good | {"values": [float("nan")] * n}),
        "infinity": lambda: _pack(good | {"values": [float("inf"), *values[1:]]}),
        "huge_angles": lambda: _pack(good | {"values": [1e308] * n}),
        "string_values": lambda: _pack(good | {"values": [str(v) for v in values]}),
        "wrong_count": lambda: _pack(good | {"values": values[:-1]}),
        "too_many_values": lambda: _pack(good | {"values": [0.0] * (MAX_CHANNELS + 1)}),
        "unknown_layout": lambda: _pack(good | {"layout": "0123456789abcdef"}),
        "names_and_values_differ": lambda: _pack(good | {"layout": None, "channels": channels[:-1]}),
        "missing_channels": lambda: _pack(good | {"layout": None, "channels": [f"x{j}" for j in range(n)]}),
        "extra_field": lambda: _pack(good | {"admin": True}),
        "deep_nesting": lambda: b"\x91" * 2000 + b"\x00",
        "non_string_keys": lambda: _pack({1: 2, "v": 2}),
        "extension_type": lambda: _pack(msgpack.ExtType(5, b"\x00" * 8)),
        "too_large": lambda: b"\x00" * (MAX_PAYLOAD + 1 + int(rng.integers(0, 200_000))),
    }
    return payloads[kind]()


#: Every kind of bad message and the reason the service gives it.
KINDS: dict[str, str] = {
    "random_bytes": "malformed",
    "random_long": "malformed",
    "truncated": "malformed",
    "not_a_map": "schema",
    "scalar": "schema",
    "no_version": "schema",
    "no_kind": "schema",
    "wrong_version": "schema",
    "float_version": "schema",
    "float_seq": "schema",
    "wrong_kind": "schema",
    "unknown_kind": "schema",
    "no_performer": "schema",
    "other_performer": "schema",
    "negative_seq": "schema",
    "huge_seq": "schema",
    "string_seq": "schema",
    "bool_time": "schema",
    "negative_time": "schema",
    "no_values": "schema",
    "nan": "non_finite",
    "infinity": "non_finite",
    "huge_angles": "out_of_range",
    "string_values": "schema",
    "wrong_count": "channels",
    "too_many_values": "schema",
    "unknown_layout": "layout",
    "names_and_values_differ": "channels",
    "missing_channels": "channels",
    "extra_field": "schema",
    "deep_nesting": "malformed",
    "non_string_keys": "malformed",
    "extension_type": "schema",
    "too_large": "too_large",
    # On the key, not in the payload: a performer id that is not one key chunk of the allowed characters.
    "bad_id": "schema",
}


def hostile_messages(channels: list[str], n: int, seed: int = 0, kinds: list[str] | None = None) -> Iterator[Hostile]:
    """``n`` bad messages, cycling through ``kinds`` (all of :data:`KINDS` by default).

    Each kind comes from a performer of its own (``fuzz-<kind>``), so a service's per-performer
    counts tell the kinds apart; ``bad_id`` messages come on keys whose id is 65 to 200 characters.

    Parameters
    ----------
    channels : list of str
        The vocabulary's channels (frames that are wrong in one way only need the others right).
    n : int
        Messages to make.
    seed : int, optional
    kinds : list of str, optional
        Some of :data:`KINDS`.
    """
    chosen = list(KINDS) if kinds is None else kinds
    unknown = [k for k in chosen if k not in KINDS]
    if unknown:
        raise ValueError(f"kinds: unknown {unknown[:3]}, expected some of {list(KINDS)[:5]}...")
    rng = np.random.default_rng(seed)
    for i in range(n):
        kind = chosen[i % len(chosen)]
        if kind == "bad_id":
            performer = "x" * int(rng.integers(65, 200))
            frame = Frame(performer="valid", seq=i, t=0.0, values=[0.0] * len(channels), layout=layout_id(channels))
            yield Hostile(kind, performer, encode(frame), KINDS[kind])
            continue
        performer = f"fuzz-{kind.replace('_', '-')}"
        yield Hostile(kind, performer, _messages(kind, performer, channels, rng, i), KINDS[kind])
