"""Biovision BVH reader (joint hierarchy with per-joint channels, then one line per frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from primitives.data.motion import Motion
from primitives.errors import MotionFormatError
from primitives.kinematics.skeleton import BvhJoint, bvh_tree

__all__ = ["read_bvh"]

_END = "__end__"

_CHANNEL_NAMES = {
    "xposition": "tx",
    "yposition": "ty",
    "zposition": "tz",
    "xrotation": "rx",
    "yrotation": "ry",
    "zrotation": "rz",
}


def read_bvh(path: str | Path) -> Motion:
    """Read a BVH file.

    Parameters
    ----------
    path : str or Path
        The ``.bvh`` file.

    Returns
    -------
    Motion
        Channels ``"<joint> <dof>"`` in file order; ``euler="bvh"`` (a joint's rotation is the
        product of its rotation channels in the order listed); ``skeleton`` the HIERARCHY's
        joints, offsets and end sites (:func:`~primitives.kinematics.skeleton.bvh_tree`).
    """
    path = Path(path)
    try:
        lines = path.read_bytes().decode("latin-1").splitlines()
    except OSError as error:
        raise MotionFormatError(path, f"cannot be read ({error.strerror})") from None
    channels, joints, motion_at = _hierarchy(path, lines)
    try:
        # A HIERARCHY that is no one skeleton (two roots, a name used twice) still gives its
        # channels: such a motion has rotations, and no positions.
        skeleton = bvh_tree(path.stem, joints) if joints is not None else None
    except ValueError:
        skeleton = None
    n_frames, frame_time, row = _motion_header(path, lines, motion_at)
    values = _frames(path, lines, row, n_frames, len(channels))
    return Motion(values, tuple(channels), 1.0 / frame_time, name=str(path), euler="bvh", skeleton=skeleton)


def _hierarchy(path: Path, lines: list[str]) -> tuple[list[str], list[BvhJoint] | None, int]:
    """The channels the HIERARCHY declares (``"<joint> <dof>"`` in order), its joints (None
    where a joint's name is declared twice), and the MOTION line number."""
    channels: list[str] = []
    joints: dict[str, dict[str, object]] = {}
    joint_stack: list[str] = []
    pending: str | None = None
    number = 0
    motion_at: int | None = None
    twice = False
    for number, raw in enumerate(lines, start=1):
        words = raw.split()
        if not words:
            continue
        key = words[0].upper()
        if key in ("ROOT", "JOINT"):
            if len(words) < 2:
                raise MotionFormatError(path, f"{key} without a name", number)
            twice = twice or words[1] in joints
            pending = words[1]
            parent = next((j for j in reversed(joint_stack) if j != _END), "")
            joints[pending] = {"parent": parent, "offset": (0.0, 0.0, 0.0), "rotations": ()}
        elif key == "END":
            pending = _END
        elif key == "{":
            joint_stack.append(pending if pending is not None else _END)
            pending = None
        elif key == "}":
            if not joint_stack:
                raise MotionFormatError(path, "unbalanced '}'", number)
            joint_stack.pop()
        elif key == "OFFSET" and joint_stack:
            offset = _offset(path, words, number)
            if joint_stack[-1] == _END:
                owner = next((j for j in reversed(joint_stack) if j != _END), None)
                if owner is not None:
                    joints[owner]["end"] = offset
            else:
                joints[joint_stack[-1]]["offset"] = offset
        elif key == "CHANNELS":
            if not joint_stack or joint_stack[-1] == _END:
                raise MotionFormatError(path, "CHANNELS outside a joint", number)
            dofs = _channels(path, words, number)
            joints[joint_stack[-1]]["rotations"] = tuple(d for d in dofs if d.startswith("r"))
            channels += [f"{joint_stack[-1]} {dof}" for dof in dofs]
        elif key == "MOTION":
            motion_at = number
            break
    if motion_at is None:
        raise MotionFormatError(path, "no MOTION section", number)
    if joint_stack:
        raise MotionFormatError(path, "hierarchy not closed before MOTION", motion_at)
    if not channels:
        raise MotionFormatError(path, "the hierarchy declares no channels", motion_at)
    found = None if twice else [BvhJoint(name, **fields) for name, fields in joints.items()]  # type: ignore[arg-type]
    return channels, found, motion_at


def _offset(path: Path, words: list[str], number: int) -> tuple[float, float, float]:
    try:
        x, y, z = (float(w) for w in words[1:4])
    except ValueError:
        raise MotionFormatError(path, "OFFSET needs three numbers", number) from None
    if len(words) != 4 or not all(np.isfinite((x, y, z))):
        raise MotionFormatError(path, "OFFSET needs three finite numbers", number)
    return x, y, z


def _channels(path: Path, words: list[str], number: int) -> list[str]:
    """The dofs of a CHANNELS line (``"tx"``, ``"rz"``, ...), in its order."""
    try:
        count = int(words[1])
    except (IndexError, ValueError):
        raise MotionFormatError(path, "CHANNELS without a count", number) from None
    names = words[2:]
    if len(names) != count:
        raise MotionFormatError(path, f"CHANNELS announces {count} channels but names {len(names)}", number)
    dofs = []
    for name in names:
        dof = _CHANNEL_NAMES.get(name.lower())
        if dof is None:
            raise MotionFormatError(path, f"unknown channel {name!r}", number)
        dofs.append(dof)
    return dofs


def _motion_header(path: Path, lines: list[str], motion_at: int) -> tuple[int, float, int]:
    """``Frames:`` and ``Frame Time:`` after MOTION, and the line (0-based index) after them."""
    header: dict[str, str] = {}
    row = motion_at
    while row < len(lines) and len(header) < 2:
        text = lines[row].strip()
        row += 1
        if not text:
            continue
        key, _, value = text.partition(":")
        header[key.strip().lower()] = value.strip()
    try:
        n_frames = int(header["frames"])
        frame_time = float(header["frame time"])
    except (KeyError, ValueError):
        raise MotionFormatError(path, "expected 'Frames:' and 'Frame Time:' after MOTION", row) from None
    if frame_time <= 0:
        raise MotionFormatError(path, f"Frame Time must be positive, got {frame_time}", row)
    return n_frames, frame_time, row


def _frames(path: Path, lines: list[str], row: int, n_frames: int, n_channels: int) -> np.ndarray:
    """The frame lines after the MOTION header, ``(n_frames, n_channels)``."""
    values = np.empty((n_frames, n_channels))
    frame = 0
    for number in range(row + 1, len(lines) + 1):
        words = lines[number - 1].split()
        if not words:
            continue
        if frame >= n_frames:
            raise MotionFormatError(path, f"more frame lines than the {n_frames} announced", number)
        if len(words) != n_channels:
            raise MotionFormatError(
                path,
                f"frame {frame + 1} has {len(words)} values, the hierarchy declares {n_channels} channels",
                number,
            )
        try:
            values[frame] = [float(w) for w in words]
        except ValueError:
            raise MotionFormatError(path, f"not a number in frame {frame + 1}", number) from None
        if not np.all(np.isfinite(values[frame])):
            raise MotionFormatError(path, f"non-finite value in frame {frame + 1}", number)
        frame += 1
    if frame != n_frames:
        raise MotionFormatError(path, f"{frame} frame lines, {n_frames} announced (truncated?)", len(lines))
    return values
