"""Labels CSV files: ``file,label[,start,end]`` rows naming motion files and segments.

``file`` is relative to the CSV's folder (an absolute path is taken as is): a motion file or a
rosbag2 folder. ``start`` and ``end`` are 1-based inclusive frame numbers; or ``start_time`` and
``end_time`` give the segment in seconds from the motion's first frame (the frames whose time
``i / fps`` lies in ``[start_time, end_time)``), which suits a ROS 2 recording. Without either
the whole file is one segment. An optional ``topic`` column names a recording's JointState
topic. Extra columns are ignored. Header lines may carry Latin-1 bytes.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from primitives.data.io import MOTION_SUFFIXES, is_motion_path
from primitives.errors import MotionFormatError

__all__ = ["LabelRow", "read_labels"]


@dataclass(frozen=True)
class LabelRow:
    """One row of a labels file.

    Attributes
    ----------
    path : Path
        The motion file.
    label : str
    start, stop : int or None
        0-based half-open frame range (``None``: the whole file, or a range in seconds).
    line : int
        Line in the CSV, for messages.
    group : str
        The row's group (actor, subject, session) for group validation and calibration: the
        ``group`` column, or the column :func:`read_labels` is told to use, else the file.
    seconds : tuple of float, or None
        ``(start_time, end_time)`` when the row gives its range in seconds; the loader turns it
        into frames once the motion's frame rate is known.
    topic : str or None
        The JointState topic of a ROS 2 recording (``None``: its only one).
    """

    path: Path
    label: str
    start: int | None
    stop: int | None
    line: int
    group: str
    seconds: tuple[float, float] | None = None
    topic: str | None = None

    def frames(self, fps: float) -> tuple[int | None, int | None]:
        """The 0-based half-open frame range at ``fps`` frames per second."""
        if self.seconds is None:
            return self.start, self.stop
        first, last = self.seconds
        return int(np.ceil(first * fps - 1e-6)), int(np.ceil(last * fps - 1e-6))


def read_labels(csv_path: str | Path, group_by: str | None = None) -> list[LabelRow]:
    """Read a labels CSV file.

    Parameters
    ----------
    csv_path : str or Path
    group_by : str, optional
        The column that names each row's group; default the ``group`` column when there is
        one, else every file is its own group.

    Raises
    ------
    MotionFormatError
        Naming the CSV and line: missing columns, a missing motion file, a bad frame range.
    """
    csv_path = Path(csv_path)
    try:
        text = csv_path.read_bytes().decode("latin-1")
    except OSError as error:
        raise MotionFormatError(csv_path, f"cannot be read ({error.strerror})") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise MotionFormatError(csv_path, "empty labels file")
    header = [h.strip().lower() for h in rows[0]]
    for needed in ("file", "label"):
        if needed not in header:
            raise MotionFormatError(csv_path, f"header has no {needed!r} column: {rows[0]}", 1)
    has_range = "start" in header and "end" in header
    has_times = "start_time" in header and "end_time" in header
    col = {name: header.index(name) for name in header}
    group_column = group_by.strip().lower() if group_by is not None else ("group" if "group" in col else None)
    if group_column is not None and group_column not in col:
        raise MotionFormatError(csv_path, f"header has no {group_by!r} column to group by: {rows[0]}", 1)
    out: list[LabelRow] = []
    folder = csv_path.parent
    for number, row in enumerate(rows[1:], start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) < len(header):
            raise MotionFormatError(csv_path, f"row has {len(row)} columns, header has {len(header)}", number)
        path = folder / row[col["file"]].strip()
        if not path.exists():
            raise MotionFormatError(csv_path, f"motion file {str(path)!r} does not exist", number)
        if not is_motion_path(path):
            raise MotionFormatError(
                csv_path, f"{path.name!r} is not a motion file {MOTION_SUFFIXES} or rosbag2 folder", number
            )
        start = stop = None
        if has_range and row[col["start"]].strip():
            try:
                first, last = int(row[col["start"]]), int(row[col["end"]])
            except ValueError:
                raise MotionFormatError(csv_path, "start and end must be integers", number) from None
            if not 1 <= first <= last:
                raise MotionFormatError(csv_path, f"bad frame range {first}..{last}", number)
            start, stop = first - 1, last
        seconds = _seconds(csv_path, row, col, number) if has_times and start is None else None
        topic = row[col["topic"]].strip() or None if "topic" in col else None
        label = row[col["label"]].strip()
        if not label:
            raise MotionFormatError(csv_path, "empty label", number)
        group = row[col[group_column]].strip() if group_column is not None else str(path)
        if not group:
            raise MotionFormatError(csv_path, f"empty {group_column!r} (group) value", number)
        out.append(LabelRow(path, label, start, stop, number, group, seconds, topic))
    if not out:
        raise MotionFormatError(csv_path, "no rows")
    return out


def _seconds(csv_path: Path, row: list[str], col: dict[str, int], number: int) -> tuple[float, float] | None:
    """A row's ``(start_time, end_time)``, or None when both are empty."""
    first, last = row[col["start_time"]].strip(), row[col["end_time"]].strip()
    if not first and not last:
        return None
    try:
        begin, end = float(first), float(last)
    except ValueError:
        raise MotionFormatError(csv_path, "start_time and end_time must be numbers of seconds", number) from None
    if not (math.isfinite(begin) and math.isfinite(end) and 0 <= begin < end):
        raise MotionFormatError(csv_path, f"bad time range {first}..{last} s", number)
    return begin, end
