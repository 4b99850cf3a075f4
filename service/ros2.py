"""ROS 2 on Zenoh: rmw_zenoh's key layout and attachment, and JointState frames to vocabulary channels.

rmw_zenoh (ROS 2 Jazzy and later) publishes a topic's CDR messages on the key
``<domain_id>/<topic without its leading slash>/<DDS type name>/<type hash>``, e.g.
``0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...``, with an attachment of
three fields serialized by zenoh-ext: the publisher's sequence number (int64), its source
timestamp in nanoseconds (int64) and its 16-byte gid. ``zenoh-bridge-ros2dds`` maps a DDS topic
to the key of its name (``joint_states``), without domain, type or attachment.

:class:`JointMap` turns a decoded JointState into the vocabulary's channel order in degrees:
a joint named ``<bone>_<dof>`` is the channel ``"<bone> <dof>"``, and a joint map (JSON, names
to channels or ``null``) renames or drops the joints that are named otherwise.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from primitives.data.io.ros2 import channel_of, rotation_mask, typestore
from service.owners import Owners
from service.settings import JOINT_STATE_KEY

__all__ = [
    "JOINT_STATE_KEY",
    "STRING",
    "Attachment",
    "JointMap",
    "dds_type_name",
    "encode_string",
    "rmw_key",
    "type_hash",
]

STRING = "std_msgs/msg/String"
_ATTACHMENT = struct.Struct("<qq16s")


def dds_type_name(typename: str) -> str:
    """The DDS name of a ROS type: ``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_``."""
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


@cache
def type_hash(typename: str) -> str:
    """The type's REP 2011 hash (``RIHS01_<sha256>``), as rmw_zenoh puts it in keys."""
    return str(typestore().hash_rihs01(typename))


def rmw_key(topic: str, typename: str, domain: int = 0) -> str:
    """The key rmw_zenoh publishes ``topic`` of type ``typename`` on in ``domain``."""
    if not 0 <= domain <= 232:
        raise ValueError(f"domain must be 0..232 (ROS_DOMAIN_ID), got {domain}")
    name = topic.strip("/")
    if not name or "//" in name or any(c in name for c in "*$?#"):
        raise ValueError(f"topic {topic!r} is not a ROS topic name")
    return f"{domain}/{name}/{dds_type_name(typename)}/{type_hash(typename)}"


@dataclass(frozen=True)
class Attachment:
    """rmw_zenoh's per-message attachment."""

    sequence: int
    source_ns: int
    gid: bytes

    def encode(self) -> bytes:
        """The 32 bytes rmw_zenoh sends."""
        return _ATTACHMENT.pack(self.sequence, self.source_ns, self.gid)

    @staticmethod
    def decode(data: bytes | None) -> Attachment | None:
        """The attachment, or None when ``data`` is not rmw_zenoh's (absent, or another layout)."""
        if data is None or len(data) != _ATTACHMENT.size:
            return None
        sequence, source_ns, gid = _ATTACHMENT.unpack(data)
        return Attachment(sequence, source_ns, gid)

    @staticmethod
    def new_gid() -> bytes:
        """A random publisher gid."""
        return os.urandom(16)


def encode_string(text: str) -> bytes:
    """A CDR ``std_msgs/msg/String``."""
    store = typestore()
    return bytes(store.serialize_cdr(store.types[STRING](data=text), STRING))


class JointMap:
    """JointState joint names to the vocabulary's channels, in its order and in degrees.

    Parameters
    ----------
    channels : sequence of str
        The vocabulary's channels.
    renames : mapping of str to (str or None), optional
        Joint names that are not ``<bone>_<dof>``: the channel each stands for, or None to
        ignore that joint.
    max_layouts : int, optional
        Distinct name lists remembered at most (each costs one index array).
    per_performer : int, optional
        Name lists one performer holds at most; a list is freed with its last performer
        (:class:`~service.owners.Owners`), as the channel layouts are.
    """

    def __init__(
        self,
        channels: Sequence[str],
        renames: Mapping[str, str | None] | None = None,
        max_layouts: int = 64,
        per_performer: int = 4,
    ) -> None:
        self.channels = tuple(channels)
        self.renames = dict(renames or {})
        self.max_layouts = max_layouts
        self._orders: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self.owners: Owners[tuple[str, ...]] = Owners(per_performer)
        self._rotation = rotation_mask(self.channels)

    def _channel(self, name: str) -> str | None:
        return self.renames[name] if name in self.renames else channel_of(name)

    def _order(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray] | str:
        known = self._orders.get(names)
        if known is not None:
            return known
        if len(self._orders) >= self.max_layouts:
            return f"too many joint name lists (max_layouts {self.max_layouts})"
        wanted = set(self.channels)
        index: dict[str, int] = {}
        unknown: list[str] = []
        for i, name in enumerate(names):
            if name in self.renames and self.renames[name] is None:
                continue
            channel = self._channel(name)
            if channel is None or (channel not in wanted and name not in self.renames):
                unknown.append(name)
            elif channel in index:
                return f"joint {name!r} repeats channel {channel!r}"
            else:
                index[channel] = i
        if unknown:
            return f"{len(unknown)} joint name(s) not in the vocabulary or joint map, e.g. {unknown[:3]}"
        missing = [c for c in self.channels if c not in index]
        if missing:
            return f"JointState lacks {len(missing)} vocabulary channel(s), e.g. {missing[:3]}"
        order = np.array([index[c] for c in self.channels])
        self._orders[names] = (order, self._rotation)
        return order, self._rotation

    def __len__(self) -> int:
        return len(self._orders)

    def release(self, performer: str) -> None:
        """``performer`` was evicted: the name lists no other performer holds are freed."""
        for names in self.owners.release(performer):
            self._orders.pop(names, None)

    def values(self, names: tuple[str, ...], positions: np.ndarray, performer: str = "") -> np.ndarray | str:
        """The positions in the vocabulary's channel order (rotations in degrees), or why not.

        ``performer`` holds the name list from now on (:meth:`release`)."""
        found = self._order(names)
        if isinstance(found, str):
            return found
        for old in self.owners.use(performer, names):
            self._orders.pop(old, None)
        order, rotation = found
        values = positions[order]
        values[rotation] = np.degrees(values[rotation])
        return values
