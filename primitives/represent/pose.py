"""Pose features: the positions of a substructure's joints in the heading-free body frame.

The alternative to :class:`~primitives.represent.features.FeatureLayout`'s per-bone rotations
(``TrainerConfig.features = "positions"``). Every frame is posed on the canonical skeleton
(:data:`~primitives.kinematics.CANONICAL`, the same for every performer) by forward kinematics;
each substructure's features are the end points of its bones relative to the end of its first
bone's parent (the thorax for an arm, the hip for a leg, the root for the torso), in the body
frame (root position subtracted, heading undone) and in leg lengths; a substructure holding the
root also gets the root's tilt, as with rotations. The same body pose of two performers of
different sizes gives the same features, which is what recognizing a new performer asks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from primitives.errors import TrainingDataError
from primitives.kinematics.canonical import CANONICAL
from primitives.kinematics.forward import ROTATION_AXES, body_frame, joint_frames, posed
from primitives.kinematics.skeleton import BoneTree
from primitives.represent.features import UP_AXIS, FeatureLayout

__all__ = ["FrameLayout", "PoseLayout", "frame_layouts"]


@dataclass(frozen=True)
class PoseLayout:
    """Position features of groups of bones (one group per substructure) of a channel layout.

    Attributes
    ----------
    channels : tuple of str
    convention : str
        Always ``"acclaim"`` (the canonical skeleton is an ASF skeleton).
    groups : tuple of tuple of str
        Each substructure's bones, in order.
    tree : BoneTree
    """

    channels: tuple[str, ...]
    convention: str
    groups: tuple[tuple[str, ...], ...]
    tree: BoneTree = CANONICAL
    _index: list[tuple[np.ndarray, int, bool]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.convention != "acclaim":
            raise ValueError(
                f"features 'positions' pose motions on an ASF skeleton; this motion is in the {self.convention!r} "
                "Euler convention (use features 'rotations')"
            )
        self.tree.check_channels(self.channels)
        names = {"root": -1} | {b.name: i for i, b in enumerate(self.tree.bones)}
        index = []
        for group in self.groups:
            unknown = [b for b in group if b not in names]
            if unknown:
                raise ValueError(f"the skeleton {self.tree.name!r} has no bone(s) {unknown}")
            bones = [b for b in group if b != "root"]
            first = bones[0] if bones else None
            base = names[self.tree.bone(first).parent] if first is not None else -1
            index.append((np.array([names[b] for b in bones], dtype=np.int64), base, "root" in group))
        object.__setattr__(self, "_index", index)

    @classmethod
    def for_substructures(
        cls, channels: tuple[str, ...], groups: Sequence[Sequence[str]], convention: str = "acclaim"
    ) -> list[PoseLayout]:
        """One layout per substructure (each of one group), over the same channels."""
        return [cls(tuple(channels), convention, (tuple(g),)) for g in groups]

    @classmethod
    def combine(cls, layouts: Sequence[PoseLayout]) -> PoseLayout:
        """One layout giving every layout's features side by side (the live path's)."""
        first = layouts[0]
        return cls(first.channels, first.convention, tuple(g for lay in layouts for g in lay.groups), first.tree)

    @property
    def size(self) -> int:
        """Features per frame."""
        return sum(3 * len(bones) + (3 if root else 0) for bones, _, root in self._index)

    def transform(self, values: np.ndarray) -> np.ndarray:
        """Features of frames (n_frames, n_channels) of Acclaim angles: (n_frames, size)."""
        values = np.atleast_2d(np.asarray(values, dtype=np.float64))
        if values.shape[1] != len(self.channels):
            raise ValueError(f"values has {values.shape[1]} channels, the pose layout expects {len(self.channels)}")
        n = values.shape[0]
        ends, position, root = posed(self.tree, self.channels, values)
        body = body_frame(ends, position, root, self.tree.leg_length())
        parts = []
        for bones, base, has_root in self._index:
            if has_root:
                # World up in the root frame, scaled as a bone rotation of the same angle would be.
                parts.append(np.sqrt(2.0) * root[:, UP_AXIS, :])
            if len(bones):
                start = body[:, base] if base >= 0 else np.zeros((n, 3))
                parts.append((body[:, bones] - start[:, None, :]).reshape(n, -1))
        return np.hstack(parts)

    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """The layout as the arrays of :func:`~primitives.recognize.kernels.store_pose_features`
        (built once per layout): per bone its angle columns and axes (``-1`` unused), joint frame,
        parent (``-1`` the root), length and rest direction; the root's angle and position
        columns; the leg length; and per feature triple ``(kind, bone, base)`` (kind 0 the
        root's up row, 1 a bone's end relative to its base's, base ``-1`` the root)."""
        cached = self.__dict__.get("_kernel_arrays")
        if cached is not None:
            return cached
        tree, index = self.tree, {c: i for i, c in enumerate(self.channels)}
        names = {"root": -1} | {b.name: i for i, b in enumerate(tree.bones)}
        n = len(tree.bones)
        cols, axes = np.full((n, 3), -1, dtype=np.int64), np.full((n, 3), -1, dtype=np.int64)
        for b, bone in enumerate(tree.bones):
            present = [d for d in bone.dofs if f"{bone.name} {d}" in index]
            for k, d in enumerate(present):
                cols[b, k], axes[b, k] = index[f"{bone.name} {d}"], ROTATION_AXES[d]
        rcols, raxes = np.full(3, -1, dtype=np.int64), np.full(3, -1, dtype=np.int64)
        rotations = [d for d in tree.root_dofs if d in ROTATION_AXES and f"root {d}" in index]
        for k, d in enumerate(rotations):
            rcols[k], raxes[k] = index[f"root {d}"], ROTATION_AXES[d]
        pcols = np.array([index.get(f"root {d}", -1) for d in ("tx", "ty", "tz")], dtype=np.int64)
        spec = []
        for bones, base, has_root in self._index:
            if has_root:
                spec.append((0, -1, -1))
            spec += [(1, int(b), base) for b in bones]
        arrays = (
            cols,
            axes,
            np.stack(joint_frames(tree)),
            np.array([names[bone.parent] for bone in tree.bones], dtype=np.int64),
            np.array([bone.length for bone in tree.bones], dtype=np.float64),
            np.array([bone.direction for bone in tree.bones], dtype=np.float64),
            rcols,
            raxes,
            pcols,
            np.array([tree.leg_length()], dtype=np.float64),
            np.array(spec, dtype=np.int64).reshape(-1, 3),
        )
        object.__setattr__(self, "_kernel_arrays", arrays)
        return arrays

    def store(self, frames: np.ndarray, buffer: np.ndarray, first: int) -> None:
        """The features of ``frames`` into the ring ``buffer`` (2 L, size), as
        :func:`~primitives.recognize.kernels.store_features` does for rotations."""
        length = buffer.shape[0] // 2
        features = self.transform(frames[-length:])
        start = first + max(0, len(frames) - length)
        for i, row in enumerate(features):
            at = (start + i) % length
            buffer[at] = row
            buffer[at + length] = row


#: What a substructure's per-frame features are made by: rotations or positions.
FrameLayout = FeatureLayout | PoseLayout


def frame_layouts(
    channels: tuple[str, ...], groups: Sequence[Sequence[str]], euler: str, features: str = "rotations"
) -> list[FrameLayout]:
    """One feature layout per substructure: rotations, or positions on the canonical skeleton.

    Raises
    ------
    TrainingDataError
        Positions of a motion the canonical skeleton cannot pose (not Acclaim, or bones it lacks).
    """
    if features == "rotations":
        return [FeatureLayout.from_channels(channels, tuple(g), euler) for g in groups]
    try:
        return list(PoseLayout.for_substructures(channels, groups, euler))
    except ValueError as error:
        raise TrainingDataError(f"features 'positions': {error}") from None
