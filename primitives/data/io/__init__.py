"""Motion file readers: ASF/AMC, BVH and CSV, chosen by file suffix."""

from __future__ import annotations

from pathlib import Path

from primitives.data.io.asf_amc import CMU_DOFS, Skeleton, read_amc, read_asf
from primitives.data.io.bvh import read_bvh
from primitives.data.io.csvmotion import read_csv_motion, write_csv_motion
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError

__all__ = [
    "CMU_DOFS",
    "MOTION_SUFFIXES",
    "Skeleton",
    "find_skeleton",
    "read_amc",
    "read_asf",
    "read_bvh",
    "read_csv_motion",
    "read_motion",
    "write_csv_motion",
]

MOTION_SUFFIXES = (".amc", ".bvh", ".csv")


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


def read_motion(path: str | Path) -> Motion:
    """Read a motion file by its suffix (``.amc``, ``.bvh``, ``.csv``).

    For an AMC file the skeleton is found with :func:`find_skeleton`; without one the
    CMU/Vicon dof lists are used.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.exists():
        raise MotionFormatError(path, "no such file")
    if suffix == ".amc":
        asf = find_skeleton(path)
        return read_amc(path, read_asf(asf) if asf is not None else None)
    if suffix == ".bvh":
        return read_bvh(path)
    if suffix == ".csv":
        return read_csv_motion(path)
    raise MotionFormatError(path, f"unknown motion format {suffix!r} (expected one of {MOTION_SUFFIXES})")
