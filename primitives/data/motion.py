"""The in-memory motion type shared by every reader and by the trainer."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from primitives.kinematics.skeleton import BoneTree

__all__ = ["DOF_NAMES", "Motion", "split_channel"]

#: Degree-of-freedom names a channel may carry after its bone name ("lhumerus rx").
DOF_NAMES = ("tx", "ty", "tz", "rx", "ry", "rz")

EulerConvention = Literal["acclaim", "bvh"]


def split_channel(channel: str) -> tuple[str, str]:
    """Split a channel name ``"<bone> <dof>"`` into bone and degree of freedom.

    Parameters
    ----------
    channel : str
        For example ``"lhumerus rx"``.

    Returns
    -------
    bone, dof : str
        ``dof`` is one of :data:`DOF_NAMES`.
    """
    parts = channel.split()
    if len(parts) != 2 or parts[1] not in DOF_NAMES:
        raise ValueError(f"channel {channel!r} is not of the form '<bone> <dof>' with dof in {DOF_NAMES}")
    return parts[0], parts[1]


@dataclass(frozen=True)
class Motion:
    """A joint-angle motion: one value per channel per frame.

    Parameters
    ----------
    values : ndarray of shape (n_frames, n_channels)
        Joint angles in degrees (translations in the file's length unit).
    channels : tuple of str
        ``"<bone> <dof>"`` per column, e.g. ``"root tx"``, ``"lhumerus rx"``.
    fps : float
        Frames per second.
    name : str, default=""
        Where the motion came from (a file path, or a generator's name).
    euler : {"acclaim", "bvh"}, default="acclaim"
        How a bone's listed rotation channels compose. ``"acclaim"``: the first listed
        rotation is applied first (``R = R_last ... R_first``, ASF/AMC). ``"bvh"``: the
        listed order is the matrix product order (``R = R_first ... R_last``).
    skeleton : BoneTree, optional
        The skeleton the file declares, where a format carries one with the motion (BVH's
        ``HIERARCHY``): what features ``"positions"`` pose a BVH motion on.
    """

    values: np.ndarray
    channels: tuple[str, ...]
    fps: float
    name: str = ""
    euler: EulerConvention = "acclaim"
    skeleton: BoneTree | None = field(default=None, repr=False)
    bones: tuple[str, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim != 2:
            raise ValueError(f"values must be 2-D (n_frames, n_channels), got shape {values.shape}")
        if values.shape[1] != len(self.channels):
            raise ValueError(f"values has {values.shape[1]} columns but {len(self.channels)} channels are named")
        if not np.all(np.isfinite(values)):
            bad = int(np.argwhere(~np.isfinite(values))[0, 0])
            raise ValueError(f"values has a non-finite entry at frame {bad}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be positive, got {self.fps}")
        if self.euler not in ("acclaim", "bvh"):
            raise ValueError(f"euler must be 'acclaim' or 'bvh', got {self.euler!r}")
        bones: list[str] = []
        for channel in self.channels:
            bone, _ = split_channel(channel)
            if bone not in bones:
                bones.append(bone)
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "channels", tuple(self.channels))
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "bones", tuple(bones))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.values.shape[0])

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.n_frames / self.fps

    def slice(self, start: int, stop: int) -> Motion:
        """Frames ``start`` (inclusive) to ``stop`` (exclusive), 0-based."""
        if not 0 <= start < stop <= self.n_frames:
            raise ValueError(f"slice [{start}, {stop}) is outside the motion's {self.n_frames} frames")
        return Motion(self.values[start:stop], self.channels, self.fps, self.name, self.euler, self.skeleton)

    def select(self, channels: tuple[str, ...] | list[str]) -> Motion:
        """Only the named channels, in the order given."""
        index = {c: i for i, c in enumerate(self.channels)}
        missing = [c for c in channels if c not in index]
        if missing:
            raise ValueError(f"motion {self.name!r} has no channel(s) {missing}")
        columns = [index[c] for c in channels]
        return Motion(self.values[:, columns], tuple(channels), self.fps, self.name, self.euler, self.skeleton)
