"""ROS 2 ``sensor_msgs/msg/JointState``: CDR messages, rosbag2 recordings and MCAP files.

A JointState names each joint ``<bone>_<dof>`` (``lhumerus_rx``), the channel ``"<bone> <dof>"``
with its space made an underscore (Adonis names its joints the same way). Rotations travel in
radians and are degrees in a :class:`~primitives.data.motion.Motion`; translations (``tx``,
``ty``, ``tz``) keep their length unit. The CDR (de)serialization and the rosbag2 reader and
writer are ``rosbags``'; a bare ``.mcap`` file is written with the ``mcap`` library (schema
``ros2msg``, messages ``cdr``), the layout ``ros2 bag record`` gives and ``ros2 bag play`` reads.

A recording's frame rate comes from its header stamps (the log times when every stamp is zero):
the mean step, rounded to 1/1000 Hz when it is that close. Frames whose stamps stray by more
than a quarter step from the uniform grid are resampled onto it linearly.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from primitives.data.motion import DOF_NAMES, Motion
from primitives.errors import MotionFormatError

__all__ = [
    "DEFAULT_TOPIC",
    "JOINT_STATE",
    "JointStateError",
    "JointStateSample",
    "channel_of",
    "check_joint_map",
    "decode_joint_state",
    "encode_joint_state",
    "is_rosbag",
    "joint_name",
    "joint_positions",
    "read_joint_map",
    "read_ros2",
    "rotation_mask",
    "typestore",
    "write_mcap",
    "write_rosbag2",
]

JOINT_STATE = "sensor_msgs/msg/JointState"
DEFAULT_TOPIC = "/joint_states"
#: The MCAP metadata record that carries what a JointState cannot: the Euler convention.
METADATA = "primitives.motion"
#: Joints in one message at most (the service's channel bound).
MAX_JOINTS = 512


class JointStateError(ValueError):
    """A payload is not a JointState this project can use.

    ``reason``: ``"cdr"`` (not a CDR JointState), ``"joint_lengths"`` (names and positions
    differ in number, or too many joints) or ``"non_finite"``.
    """

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        super().__init__(detail)


@dataclass(frozen=True)
class JointStateSample:
    """One decoded JointState: joint names, positions (radians, translations as sent) and stamp.

    Attributes
    ----------
    names : tuple of str
    positions : ndarray of shape (n,)
    stamp : float
        The header stamp in seconds.
    """

    names: tuple[str, ...]
    positions: np.ndarray
    stamp: float


@cache
def typestore() -> Any:
    """The ROS 2 (Jazzy) message types of ``rosbags``, built once."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def joint_name(channel: str) -> str:
    """The JointState name of a channel: ``"lhumerus rx"`` -> ``"lhumerus_rx"``."""
    return channel.replace(" ", "_")


def channel_of(name: str) -> str | None:
    """The channel a JointState name stands for (``"lhumerus_rx"`` -> ``"lhumerus rx"``), or None."""
    bone, _, dof = name.rpartition("_")
    if not bone or dof not in DOF_NAMES or " " in bone:
        return None
    return f"{bone} {dof}"


def rotation_mask(channels: Sequence[str]) -> np.ndarray:
    """Which channels are rotations (``rx``, ``ry``, ``rz``): radians in ROS, degrees here."""
    return np.array([c.rsplit(" ", 1)[-1].startswith("r") for c in channels], dtype=bool)


def joint_positions(channels: Sequence[str], values: np.ndarray) -> np.ndarray:
    """JointState positions of ``values`` (frames or one frame, degrees): rotations in radians."""
    return np.where(rotation_mask(channels), np.radians(values), values)


def encode_joint_state(names: Sequence[str], positions: np.ndarray, stamp: float) -> bytes:
    """A CDR-encoded (little-endian) JointState with ``names``, ``positions`` and ``stamp`` (seconds)."""
    store = typestore()
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape != (len(names),):
        raise ValueError(f"positions must have shape ({len(names)},), got {positions.shape}")
    sec = int(np.floor(stamp))
    nanosec = round((stamp - sec) * 1e9)
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    types = store.types
    message = types[JOINT_STATE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=""
        ),
        name=list(names),
        position=positions,
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
    return bytes(store.serialize_cdr(message, JOINT_STATE))


def decode_joint_state(payload: bytes) -> JointStateSample:
    """Decode a CDR JointState.

    Raises
    ------
    JointStateError
        When the bytes are not a JointState (bad encapsulation, truncated, another type), or
        its names and positions differ in length, or a position is not finite.
    """
    try:
        message = typestore().deserialize_cdr(payload, JOINT_STATE)
    except Exception as error:  # rosbags raises SerdeError, struct and index errors alike
        raise JointStateError("cdr", f"not a CDR {JOINT_STATE}: {str(error)[:200]}") from None
    names = tuple(message.name)
    positions = np.asarray(message.position, dtype=np.float64)
    if len(names) > MAX_JOINTS:
        raise JointStateError("joint_lengths", f"{len(names)} joints, more than {MAX_JOINTS}")
    if positions.shape != (len(names),):
        raise JointStateError("joint_lengths", f"{len(names)} joint names but {positions.size} positions")
    if not np.all(np.isfinite(positions)):
        raise JointStateError("non_finite", "a position is NaN or infinite")
    stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
    return JointStateSample(names, positions, float(stamp))


def is_rosbag(path: str | Path) -> bool:
    """Whether ``path`` is a rosbag2 folder (it holds ``metadata.yaml``)."""
    path = Path(path)
    return path.is_dir() and (path / "metadata.yaml").is_file()


def _frame_rate(stamps: np.ndarray) -> float:
    fps = float((len(stamps) - 1) / (stamps[-1] - stamps[0]))
    nice = round(fps, 3)
    return nice if abs(nice - fps) < 1e-6 * fps else fps


def _euler_of(path: Path) -> str:
    """The Euler convention written by :func:`write_mcap`, else ``"acclaim"``."""
    if path.suffix.lower() != ".mcap":
        return "acclaim"
    from mcap.reader import make_reader

    try:
        with path.open("rb") as handle:
            for record in make_reader(handle).iter_metadata():
                if record.name == METADATA:
                    return record.metadata.get("euler", "acclaim")
    except Exception:
        return "acclaim"
    return "acclaim"


def _messages(path: Path, topic: str | None) -> list[JointStateSample]:
    from rosbags.rosbag2 import Reader

    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:
        raise MotionFormatError(path, f"not a readable rosbag2 or MCAP recording ({str(error)[:200]})") from None
    try:
        joints = sorted({c.topic for c in reader.connections if c.msgtype == JOINT_STATE})
        if topic is None:
            if len(joints) != 1:
                raise MotionFormatError(path, f"name the JointState topic: the recording has {joints or 'none'}")
            topic = joints[0]
        elif topic not in joints:
            raise MotionFormatError(path, f"no {JOINT_STATE} topic {topic!r} (JointState topics: {joints})")
        connections = [c for c in reader.connections if c.topic == topic]
        out: list[JointStateSample] = []
        for _, log_time, raw in reader.messages(connections=connections):
            try:
                sample = decode_joint_state(bytes(raw))
            except JointStateError as error:
                raise MotionFormatError(path, f"message {len(out) + 1} on {topic}: {error}") from None
            out.append(
                sample if sample.stamp > 0 else JointStateSample(sample.names, sample.positions, log_time * 1e-9)
            )
        return out
    finally:
        reader.close()


def read_ros2(path: str | Path, topic: str | None = None) -> Motion:
    """Read the JointState messages of one topic of a rosbag2 folder or an MCAP file as a motion.

    Parameters
    ----------
    path : str or Path
        A rosbag2 folder (SQLite or MCAP storage) or a bare ``.mcap`` file.
    topic : str, optional
        The JointState topic; default the recording's only one.

    Raises
    ------
    MotionFormatError
        No or several JointState topics, names that are not ``<bone>_<dof>``, messages whose
        names differ from the first, stamps that go back, fewer than two messages.
    """
    path = Path(path)
    samples = _messages(path, topic)
    if len(samples) < 2:
        raise MotionFormatError(path, f"{len(samples)} JointState message(s): a motion needs two or more")
    names = samples[0].names
    channels = [channel_of(n) for n in names]
    bad = [n for n, c in zip(names, channels, strict=True) if c is None]
    if bad:
        raise MotionFormatError(path, f"joint names are not '<bone>_<dof>' with dof in {DOF_NAMES}: {bad[:5]}")
    order = {n: i for i, n in enumerate(names)}
    rows = np.empty((len(samples), len(names)))
    for i, sample in enumerate(samples):
        if sample.names != names:
            if sorted(sample.names) != sorted(names):
                raise MotionFormatError(path, f"message {i + 1} names other joints than the first")
            rows[i, [order[n] for n in sample.names]] = sample.positions
        else:
            rows[i] = sample.positions
    stamps = np.array([s.stamp for s in samples])
    if np.any(np.diff(stamps) <= 0):
        raise MotionFormatError(path, f"stamps do not increase (message {int(np.argmin(np.diff(stamps))) + 2})")
    fps = _frame_rate(stamps)
    grid = stamps[0] + np.arange(len(stamps)) / fps
    if np.max(np.abs(stamps - grid)) > 0.25 / fps:
        rows = np.column_stack([np.interp(grid, stamps, rows[:, j]) for j in range(rows.shape[1])])
    named = tuple(c for c in channels if c is not None)
    rotation = rotation_mask(named)
    rows[:, rotation] = np.degrees(rows[:, rotation])
    return Motion(rows, named, fps, str(path), _euler_of(path))  # type: ignore[arg-type]


def _definition() -> str:
    return str(typestore().generate_msgdef(JOINT_STATE, ros_version=2)[0])


def _stamps(motion: Motion, start: float) -> np.ndarray:
    return start + np.arange(motion.n_frames) / motion.fps


def _payloads(motion: Motion, start: float) -> list[tuple[int, bytes]]:
    names = [joint_name(c) for c in motion.channels]
    values = joint_positions(motion.channels, motion.values)
    stamps = _stamps(motion, start)
    return [
        (round(float(t) * 1e9), encode_joint_state(names, row, float(t))) for t, row in zip(stamps, values, strict=True)
    ]


def write_mcap(motion: Motion, path: str | Path, topic: str = DEFAULT_TOPIC, start: float = 0.0) -> None:
    """Write ``motion`` as an MCAP file of JointState messages on ``topic``, one per frame.

    Stamps (header and log time) run from ``start`` seconds at the motion's frame rate; the
    Euler convention is kept in a metadata record, which :func:`read_ros2` reads back.
    """
    from mcap.writer import CompressionType, Writer

    with Path(path).open("wb") as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="primitives")
        schema = writer.register_schema(name=JOINT_STATE, encoding="ros2msg", data=_definition().encode())
        channel = writer.register_channel(topic=topic, message_encoding="cdr", schema_id=schema)
        for sequence, (ns, payload) in enumerate(_payloads(motion, start)):
            writer.add_message(channel, log_time=ns, publish_time=ns, data=payload, sequence=sequence)
        writer.add_metadata(METADATA, {"euler": motion.euler, "fps": repr(motion.fps), "name": motion.name})
        writer.finish()


def write_rosbag2(motion: Motion, folder: str | Path, topic: str = DEFAULT_TOPIC, start: float = 0.0) -> None:
    """Write ``motion`` as a rosbag2 folder (MCAP storage) of JointState messages on ``topic``."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    folder = Path(folder)
    if folder.exists():
        raise MotionFormatError(folder, "exists: a rosbag2 folder is written new")
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(topic, JOINT_STATE, typestore=typestore())
        for ns, payload in _payloads(motion, start):
            writer.write(connection, ns, payload)


def read_joint_map(path: str | Path) -> dict[str, str | None]:
    """A JSON object mapping JointState names to channels (``null``: ignore that joint)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise MotionFormatError(path, f"not a JSON joint map ({str(error)[:200]})") from None
    return check_joint_map(data, path)


def check_joint_map(data: object, where: str | Path = "joint map") -> dict[str, str | None]:
    """Validate a joint map: names to ``"<bone> <dof>"`` channels or None."""
    if not isinstance(data, Mapping):
        raise MotionFormatError(where, 'must be a JSON object {"joint name": "<bone> <dof>" or null}')
    out: dict[str, str | None] = {}
    for name, channel in data.items():
        if channel is not None and (not isinstance(channel, str) or channel_of(joint_name(channel)) != channel):
            raise MotionFormatError(where, f"{name!r} maps to {channel!r}, not a '<bone> <dof>' channel or null")
        out[str(name)] = channel
    return out
