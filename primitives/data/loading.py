"""Loading motions: every file a labels CSV names (once each, with its ranges), or motion files and folders."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from primitives.data.io import is_motion_path, is_rosbag, read_motion
from primitives.data.labels import LabelRow, read_labels
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError, TrainingDataError
from primitives.segment.spans import TrainingRange

__all__ = ["LabeledData", "load_labeled", "load_motions", "select_ranges"]


def select_ranges(
    motions: Sequence[Motion], ranges: Sequence[TrainingRange], keep: Sequence[int]
) -> tuple[list[Motion], list[TrainingRange]]:
    """The ranges ``keep`` (indices into ``ranges``), with only the motions they use (renumbered)."""
    used = sorted({ranges[i].motion for i in keep})
    index = {m: k for k, m in enumerate(used)}
    return [motions[m] for m in used], [replace(ranges[i], motion=index[ranges[i].motion]) for i in keep]


@dataclass(frozen=True)
class LabeledData:
    """Motions and the labelled ranges over them (``ranges[i]`` is ``rows[i]``)."""

    motions: list[Motion]
    ranges: list[TrainingRange]
    rows: list[LabelRow]

    @property
    def groups(self) -> list[str]:
        """The distinct groups, in order of first appearance."""
        return list(dict.fromkeys(r.group for r in self.rows))

    def subset(self, keep: list[int]) -> LabeledData:
        """The rows ``keep`` (indices into ``ranges``), with only the motions they use."""
        if not keep:
            raise ValueError("keep is empty: a subset needs at least one row")
        motions, ranges = select_ranges(self.motions, self.ranges, keep)
        return LabeledData(motions, ranges, [self.rows[i] for i in keep])

    def split(self, group: str) -> tuple[LabeledData, LabeledData]:
        """(every other group, ``group``): a leave-one-group-out fold."""
        inside = [i for i, r in enumerate(self.rows) if r.group == group]
        if not inside:
            raise TrainingDataError(f"no rows of group {group!r} (groups: {self.groups})")
        outside = [i for i, r in enumerate(self.rows) if r.group != group]
        if not outside:
            raise TrainingDataError(f"group {group!r} holds every row: nothing left to train on")
        return self.subset(outside), self.subset(inside)


def load_labeled(csv_path: str | Path, group_by: str | None = None) -> LabeledData:
    """Read a labels CSV and every motion file it names (each file once).

    ``group_by``: the column naming each row's group (see :func:`~primitives.data.labels.read_labels`).
    """
    rows = read_labels(csv_path, group_by)
    index: dict[tuple[Path, str | None], int] = {}
    motions: list[Motion] = []
    ranges: list[TrainingRange] = []
    for row in rows:
        key = (row.path.resolve(), row.topic)
        if key not in index:
            index[key] = len(motions)
            motions.append(read_motion(row.path, row.topic))
        m = motions[index[key]]
        start, stop = row.frames(m.fps)
        if stop is not None and stop > m.n_frames:
            raise MotionFormatError(
                csv_path, f"end frame {stop} is past the {m.n_frames} frames of {row.path.name}", row.line
            )
        if start is not None and stop is not None and start >= stop:
            raise MotionFormatError(csv_path, f"the time range holds no frame at {m.fps:g} fps", row.line)
        ranges.append(TrainingRange(index[key], start, stop, row.label, row.group))
    return LabeledData(motions, ranges, rows)


def load_motions(paths: list[str | Path]) -> list[Motion]:
    """Read motion files; a folder contributes every motion file inside it (sorted)."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir() and not is_rosbag(p):
            bags = sorted(f for f in p.rglob("*") if is_rosbag(f))
            inside = [f for f in p.rglob("*") if is_motion_path(f) and not any(b in f.parents for b in bags)]
            files.extend(sorted(inside))
        else:
            files.append(p)
    if not files:
        raise MotionFormatError(str(paths), "no motion files found")
    return [read_motion(f) for f in files]
