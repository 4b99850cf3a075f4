"""Training stage 2: cut the training ranges into points (segments or windows) and their sequences."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from primitives.data.motion import Motion
from primitives.errors import TrainingDataError
from primitives.segment.segmentation import fixed_windows, velocity_segments
from primitives.segment.spans import Segment, TrainingRange
from primitives.training.config import ATOMIC_SECONDS, SEGMENTS_C_ATN, WINDOWS_C_ATN, TrainerConfig
from primitives.training.representation import Representation

__all__ = ["Segmentation", "auto_mode", "motion_groups", "segment"]

Mode = Literal["labels", "windows", "velocity"]


@dataclass(frozen=True)
class Segmentation:
    """The training points and the settings that depend on how they were cut.

    Attributes
    ----------
    mode : {"labels", "windows", "velocity"}
        ``auto`` resolved.
    segments : list of Segment
        Training points in performance order.
    sequence : ndarray of shape (n_points,)
        Sequence id of each point (consecutive points of one motion share one).
    length, hop : int
        Window length and spacing, frames (for segments: the median segment length, for the
        live recognizer's windows).
    nontrivial_window : int
        Points within which a neighbour is trivial (the windows a window overlaps).
    c_atn : float
        The adjacent-temporal-neighbour division, resolved for the mode.
    motion_groups : ndarray of shape (n_motions,) of int
        The group of each motion (a motion without one is its own group).
    reason : str
        Why ``auto`` took this mode ("" when the mode was given).
    """

    mode: Mode
    segments: list[Segment]
    sequence: np.ndarray
    length: int
    hop: int
    nontrivial_window: int
    c_atn: float
    motion_groups: np.ndarray
    reason: str = ""


def segment(
    motions: Sequence[Motion], ranges: Sequence[TrainingRange], config: TrainerConfig, rep: Representation
) -> Segmentation:
    """Cut the ranges into training points as ``config.segmentation`` says (``auto`` resolved)."""
    if not ranges:
        raise TrainingDataError("ranges is empty: nothing to train on")
    need = max(3, config.n_components + 2)
    mode: Mode
    reason = ""
    if config.segmentation == "auto":
        mode, reason = auto_mode(motions, ranges, rep.fps)
    else:
        mode = config.segmentation
    segments, length, hop = _segments(motions, ranges, config, mode, rep.features)
    if config.segmentation == "auto" and mode == "velocity" and len(segments) < need:
        reason = f"{reason}; its velocity minima gave {len(segments)} segments, so windows instead"
        mode = "windows"
        segments, length, hop = _segments(motions, ranges, config, mode, rep.features)
    if len(segments) < need:
        raise TrainingDataError(f"only {len(segments)} training segments; need at least {need}")
    window = config.nontrivial_window
    if window is None:
        window = math.ceil(length / hop) if mode == "windows" else 0
    c_atn = config.c_atn if config.c_atn is not None else (WINDOWS_C_ATN if mode == "windows" else SEGMENTS_C_ATN)
    groups = motion_groups(ranges, len(motions))
    return Segmentation(mode, segments, _sequences(segments), length, hop, window, c_atn, groups, reason)


def auto_mode(motions: Sequence[Motion], ranges: Sequence[TrainingRange], fps: float) -> tuple[Mode, str]:
    """What ``segmentation="auto"`` takes for these ranges, and why.

    - Whole files without a label (recordings straight from a capture system): ``velocity``,
      cut at minima of the summed joint velocity (the trainer falls back to ``windows`` where
      those give too few segments).
    - Whole labelled files, or labelled ranges of at most ``ATOMIC_SECONDS`` (median): ``labels``,
      one segment per range (cut clips, one action each).
    - Longer ranges inside recordings: ``windows``, overlapping windows over them.
    """
    whole = all(r.start is None and r.stop is None for r in ranges)
    if whole and all(r.label is None for r in ranges):
        return "velocity", "whole recordings without labels: cut at minima of the joint velocity"
    if whole:
        return "labels", "whole labelled files: one segment per file"
    lengths = [((r.stop or motions[r.motion].n_frames) - (r.start or 0)) / fps for r in ranges]
    median = float(np.median(lengths))
    if median <= ATOMIC_SECONDS:
        return "labels", f"labelled ranges of {median:.1f} s (median): one segment per range"
    return "windows", f"labelled ranges of {median:.1f} s (median) inside recordings: overlapping windows"


def motion_groups(ranges: Sequence[TrainingRange], n_motions: int) -> np.ndarray:
    """Group id of each motion from its ranges' ``group`` (ids in order of first appearance).

    A motion whose ranges name no group is its own group; one whose ranges name two is refused.
    """
    names: list[str | None] = [None] * n_motions
    for r in ranges:
        if r.group is None:
            continue
        if names[r.motion] not in (None, r.group):
            raise TrainingDataError(
                f"motion {r.motion} is in groups {names[r.motion]!r} and {r.group!r}: a motion has one"
            )
        names[r.motion] = r.group
    keys = [name if name is not None else ("", i) for i, name in enumerate(names)]
    ids: dict[object, int] = {}
    return np.array([ids.setdefault(k, len(ids)) for k in keys], dtype=np.int64)


def _segments(
    motions: Sequence[Motion],
    ranges: Sequence[TrainingRange],
    config: TrainerConfig,
    mode: str,
    feats: list[list[np.ndarray]],
) -> tuple[list[Segment], int, int]:
    fps = motions[0].fps
    length = max(2, round(config.window_seconds * fps))
    hop = max(1, round(config.hop_seconds * fps))
    total = sum(((r.stop or motions[r.motion].n_frames) - (r.start or 0)) for r in ranges)
    if mode == "windows" and total / hop > config.max_points:
        hop = math.ceil(total / config.max_points)
    out: list[Segment] = []
    for r in ranges:
        start = r.start or 0
        stop = r.stop if r.stop is not None else motions[r.motion].n_frames
        if not 0 <= start < stop <= motions[r.motion].n_frames:
            raise TrainingDataError(
                f"range [{start}, {stop}) is outside motion {motions[r.motion].name!r} "
                f"({motions[r.motion].n_frames} frames)"
            )
        if mode == "labels":
            out.append(Segment(r.motion, start, stop, r.label))
        elif mode == "velocity":
            body = np.hstack([f[start:stop] for f in feats[r.motion]])
            out.extend(velocity_segments(body, fps, r.motion, start, r.label))
    if mode == "windows":
        out = _span_windows(motions, ranges, length, hop)
    out.sort(key=lambda s: (s.motion, s.start))
    if mode != "windows":
        # Streaming windows as long as a typical given (or found) segment.
        length = int(np.median([s.length for s in out]))
    return out, length, hop


def _span_windows(motions: Sequence[Motion], ranges: Sequence[TrainingRange], length: int, hop: int) -> list[Segment]:
    """Windows sliding over each contiguous span of labelled frames, labelled at their centre.

    Adjacent ranges of one motion form one span, so a performance stays one sequence across its
    label changes and the windows over transitions are kept.
    """
    out: list[Segment] = []
    for motion in sorted({r.motion for r in ranges}):
        n = motions[motion].n_frames
        labels = np.full(n, None, dtype=object)
        covered = np.zeros(n, dtype=bool)
        for r in ranges:
            if r.motion == motion:
                a, b = r.start or 0, r.stop if r.stop is not None else n
                labels[a:b] = r.label
                covered[a:b] = True
        edges = np.flatnonzero(np.diff(np.r_[0, covered.astype(np.int8), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            for w in fixed_windows(int(b - a), length, hop, motion, int(a)):
                out.append(Segment(motion, w.start, w.stop, labels[(w.start + w.stop - 1) // 2]))
    return out


def _sequences(segments: list[Segment]) -> np.ndarray:
    # Consecutive points share a sequence while they follow each other in one motion.
    seq = np.zeros(len(segments), dtype=np.int64)
    for i in range(1, len(segments)):
        a, b = segments[i - 1], segments[i]
        contiguous = a.motion == b.motion and b.start <= a.stop
        seq[i] = seq[i - 1] + (0 if contiguous else 1)
    return seq
