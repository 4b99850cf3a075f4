"""Loading the motions a labels CSV names, once each."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from primitives.data.io import read_motion
from primitives.data.labels import LabelRow, read_labels
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError
from primitives.segment.spans import TrainingRange

__all__ = ["LabeledData", "load_labeled", "load_motions"]


@dataclass(frozen=True)
class LabeledData:
    """Motions and the labelled ranges over them."""

    motions: list[Motion]
    ranges: list[TrainingRange]
    rows: list[LabelRow]


def load_labeled(csv_path: str | Path) -> LabeledData:
    """Read a labels CSV and every motion file it names (each file once)."""
    rows = read_labels(csv_path)
    index: dict[Path, int] = {}
    motions: list[Motion] = []
    ranges: list[TrainingRange] = []
    for row in rows:
        key = row.path.resolve()
        if key not in index:
            index[key] = len(motions)
            motions.append(read_motion(row.path))
        m = motions[index[key]]
        if row.stop is not None and row.stop > m.n_frames:
            raise MotionFormatError(
                csv_path, f"end frame {row.stop} is past the {m.n_frames} frames of {row.path.name}", row.line
            )
        ranges.append(TrainingRange(index[key], row.start, row.stop, row.label))
    return LabeledData(motions, ranges, rows)


def load_motions(paths: list[str | Path]) -> list[Motion]:
    """Read motion files; a folder contributes every motion file inside it (sorted)."""
    from primitives.data.io import MOTION_SUFFIXES

    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files.extend(sorted(f for f in p.rglob("*") if f.suffix.lower() in MOTION_SUFFIXES))
        else:
            files.append(p)
    if not files:
        raise MotionFormatError(str(paths), "no motion files found")
    return [read_motion(f) for f in files]
