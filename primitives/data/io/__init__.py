"""Motion file readers: ASF/AMC, BVH, CSV and ROS 2 recordings (MCAP, rosbag2 folders), chosen by suffix."""

from __future__ import annotations

from pathlib import Path

from primitives.data.io.asf_amc import CMU_DOFS, Skeleton, read_amc, read_asf
from primitives.data.io.bvh import read_bvh
from primitives.data.io.csvmotion import read_csv_motion, write_csv_motion
from primitives.data.io.ros2 import is_rosbag, read_ros2
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError

__all__ = [
    "CMU_DOFS",
    "MOTION_SUFFIXES",
    "Skeleton",
    "find_skeleton",
    "is_motion_path",
    "read_amc",
    "read_asf",
    "read_bvh",
    "read_csv_motion",
    "read_motion",
    "read_ros2",
    "write_csv_motion",
]

MOTION_SUFFIXES = (".amc", ".bvh", ".csv", ".mcap")


def find_skeleton(amc: Path) -> Path | None:
    """The ASF file for an AMC file, when one can be found beside it.

    Looks for ``<stem>.asf`` in the same folder, then for the HDM05 layout
    ``.../asf/HDM_<actor>.asf`` above ``.../amc/<class>/HDM_<actor>_...amc``.
    """
    same = amc.with_suffix(".asf")
    if same.exists():
        return same
    parts = amc.stem.split("_")
    if len(parts) > 1:
        for folder in amc.parents:
            candidate = folder / "asf" / f"{parts[0]}_{parts[1]}.asf"
            if candidate.exists():
                return candidate
            if folder.name == "amc":
                break
    return None


def is_motion_path(path: Path) -> bool:
    """Whether ``path`` names a motion this module reads: a file by its suffix, or a rosbag2 folder."""
    return is_rosbag(path) or (path.suffix.lower() in MOTION_SUFFIXES and not path.is_dir())


def read_motion(path: str | Path, topic: str | None = None) -> Motion:
    """Read a motion by its suffix (``.amc``, ``.bvh``, ``.csv``, ``.mcap``) or a rosbag2 folder.

    For an AMC file the skeleton is found with :func:`find_skeleton`; without one the
    CMU/Vicon dof lists are used. ``topic`` names the JointState topic of a ROS 2 recording
    (default its only one).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.exists():
        raise MotionFormatError(path, "no such file")
    if suffix == ".mcap" or is_rosbag(path):
        return read_ros2(path, topic)
    if suffix == ".amc":
        asf = find_skeleton(path)
        return read_amc(path, read_asf(asf) if asf is not None else None)
    if suffix == ".bvh":
        return read_bvh(path)
    if suffix == ".csv":
        return read_csv_motion(path)
    raise MotionFormatError(
        path, f"unknown motion format {suffix!r} (expected one of {MOTION_SUFFIXES}, or a rosbag2 folder)"
    )
