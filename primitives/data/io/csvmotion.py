"""Plain CSV of joint angles: a header of channel names, one row per frame.

The header names each column ``"<bone> <dof>"`` (e.g. ``lhumerus rx``). An optional first column
``frame`` is ignored; an optional first column ``time`` (seconds) gives the frame rate. Lines
starting with ``#`` are comments; ``# fps: 120`` sets the frame rate.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from primitives.data.motion import Motion, split_channel
from primitives.errors import MotionFormatError

__all__ = ["read_csv_motion", "write_csv_motion"]


def _comment_fps(path: Path, row: list[str], number: int, fps: float | None) -> float | None:
    """The frame rate of a ``# fps: 120`` comment row; ``fps`` when the comment is another."""
    comment = ",".join(row).lstrip("# ").lower()
    if not comment.startswith("fps"):
        return fps
    try:
        return float(comment.split(":", 1)[-1].split("=", 1)[-1])
    except ValueError:
        raise MotionFormatError(path, f"cannot read frame rate {comment!r}", number) from None


def _header(path: Path, row: list[str], number: int) -> tuple[list[str], bool]:
    """The column names, and whether the first is a ``frame`` or ``time`` column; channels checked."""
    header = [c.strip() for c in row]
    skip_first = header[0].lower() in ("frame", "time")
    for name in header[1:] if skip_first else header:
        try:
            split_channel(name)
        except ValueError as error:
            raise MotionFormatError(path, str(error), number) from None
    return header, skip_first


def read_csv_motion(path: str | Path, fps: float | None = None) -> Motion:
    """Read a joint-angle CSV file.

    Parameters
    ----------
    path : str or Path
        The ``.csv`` file.
    fps : float, optional
        Frame rate, when the file gives none (no ``time`` column, no ``# fps:`` comment);
        120 by default.

    Returns
    -------
    Motion
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig", errors="replace")
    except OSError as error:
        raise MotionFormatError(path, f"cannot be read ({error.strerror})") from None
    file_fps: float | None = None
    header: list[str] | None = None
    rows: list[list[float]] = []
    times: list[float] = []
    skip_first = False
    for number, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip():
            continue
        if row[0].lstrip().startswith("#"):
            file_fps = _comment_fps(path, row, number, file_fps)
            continue
        if header is None:
            header, skip_first = _header(path, row, number)
            continue
        if len(row) != len(header):
            raise MotionFormatError(path, f"row has {len(row)} values, the header names {len(header)} columns", number)
        try:
            values = [float(v) for v in row]
        except ValueError:
            raise MotionFormatError(path, "not a number in this row", number) from None
        if not all(np.isfinite(values)):
            raise MotionFormatError(path, "non-finite value in this row", number)
        if skip_first:
            times.append(values[0])
            values = values[1:]
        rows.append(values)
    if header is None or not rows:
        raise MotionFormatError(path, "no header and frames")
    channels = tuple(header[1:] if skip_first else header)
    rate = fps if fps is not None else file_fps
    if header[0].lower() == "time" and len(times) > 1:
        steps = np.diff(times)
        if np.any(steps <= 0):
            raise MotionFormatError(path, "the time column must increase")
        rate = 1.0 / float(np.median(steps))
    return Motion(np.array(rows), channels, rate if rate is not None else 120.0, name=str(path))


def write_csv_motion(motion: Motion, path: str | Path) -> None:
    """Write ``motion`` as a joint-angle CSV file that :func:`read_csv_motion` reads back."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as handle:
        handle.write(f"# fps: {motion.fps!r}\n")
        writer = csv.writer(handle)
        writer.writerow(motion.channels)
        writer.writerows(motion.values.tolist())
