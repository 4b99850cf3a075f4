"""Pose features: the positions of a substructure's joints in the heading-free body frame.

The alternative to :class:`~primitives.represent.features.FeatureLayout`'s per-bone rotations
(``TrainerConfig.features = "positions"``). Every frame is posed on one skeleton by forward
kinematics: the canonical one (:data:`~primitives.kinematics.CANONICAL`, the same for every
performer) for Acclaim angles (ASF/AMC, CSV, ROS 2), and for BVH motions the first training
motion's own, which the vocabulary records (:func:`pose_skeleton`);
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

from primitives.data.motion import Motion
from primitives.errors import TrainingDataError
from primitives.kinematics.canonical import CANONICAL
from primitives.kinematics.forward import ROTATION_AXES, body_frame, joint_frames, posed
from primitives.kinematics.skeleton import BoneTree
from primitives.represent.features import UP_AXIS, FeatureLayout

__all__ = ["FrameLayout", "PoseLayout", "frame_layouts", "motion_layouts", "pose_skeleton"]


@dataclass(frozen=True)
class PoseLayout:
    """Position features of groups of bones (one group per substructure) of a channel layout.

    Attributes
    ----------
    channels : tuple of str
    convention : str
        The motions' Euler convention, the tree's (``"acclaim"`` for the canonical skeleton).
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
        if self.convention != self.tree.euler:
            raise ValueError(
                f"the skeleton {self.tree.name!r} poses {self.tree.euler!r} angles; this motion is in the "
                f"{self.convention!r} Euler convention (a BVH motion is posed on its own skeleton)"
            )
        self.tree.check_channels(self.channels)
        moved = sorted({c.split()[0] for c in self.channels if c.split()[1].startswith("t")} - {self.tree.root})
        if moved:
            raise ValueError(
                f"joint(s) {moved[:5]} have translation channels, which forward kinematics does not pose "
                "(only the root's position moves; use features 'rotations')"
            )
        names = {"root": -1} | {b.name: i for i, b in enumerate(self.tree.bones)}
        index = []
        for group in self.groups:
            unknown = [b for b in group if self.tree.root_bone(b) not in names]
            if unknown:
                raise ValueError(f"the skeleton {self.tree.name!r} has no bone(s) {unknown}")
            points, base = self.tree.points(group)
            has_root = any(self.tree.root_bone(b) == "root" for b in group)
            if not points and not has_root:
                raise ValueError(f"the bones {list(group)} move no point of the skeleton {self.tree.name!r}")
            index.append((np.array([names[b] for b in points], dtype=np.int64), names[base], has_root))
        object.__setattr__(self, "_index", index)

    @classmethod
    def for_substructures(
        cls,
        channels: tuple[str, ...],
        groups: Sequence[Sequence[str]],
        convention: str = "acclaim",
        tree: BoneTree = CANONICAL,
    ) -> list[PoseLayout]:
        """One layout per substructure (each of one group), over the same channels."""
        return [cls(tuple(channels), convention, (tuple(g),), tree) for g in groups]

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
        rotations = [d for d in tree.root_dofs if d in ROTATION_AXES and f"{tree.root} {d}" in index]
        for k, d in enumerate(rotations):
            rcols[k], raxes[k] = index[f"{tree.root} {d}"], ROTATION_AXES[d]
        pcols = np.array([index.get(f"{tree.root} {d}", -1) for d in ("tx", "ty", "tz")], dtype=np.int64)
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
    channels: tuple[str, ...],
    groups: Sequence[Sequence[str]],
    euler: str,
    features: str = "rotations",
    tree: BoneTree | None = None,
) -> list[FrameLayout]:
    """One feature layout per substructure: rotations, or positions posed on ``tree``.

    Parameters
    ----------
    channels : tuple of str
    groups : sequence of sequence of str
        Each substructure's bones.
    euler : {"acclaim", "bvh"}
    features : {"rotations", "positions"}, default="rotations"
    tree : BoneTree, optional
        The skeleton positions are posed on (:func:`pose_skeleton`); default: the canonical one.

    Raises
    ------
    TrainingDataError
        Positions of a motion the skeleton cannot pose (another convention, or bones it lacks).
    """
    if features == "rotations":
        return [FeatureLayout.from_channels(channels, tuple(g), euler) for g in groups]
    try:
        return list(PoseLayout.for_substructures(channels, groups, euler, tree or CANONICAL))
    except ValueError as error:
        raise TrainingDataError(f"features 'positions': {error}") from None


def pose_skeleton(motion: Motion) -> BoneTree:
    """The skeleton positions pose ``motion``'s frames on: its own for a BVH motion (all
    training motions and the live frames are posed on the first's, as Acclaim motions all are
    on the canonical skeleton), the canonical one otherwise.

    Raises
    ------
    TrainingDataError
        A BVH motion without its skeleton (one not read from a BVH file), or one whose rest
        pose is not y up (it reaches farther along z than along y: a z-up export), since the
        body frame undoes the heading about y.
    """
    if motion.euler == "acclaim":
        return CANONICAL
    if motion.skeleton is None:
        raise TrainingDataError(
            f"features 'positions': motion {motion.name!r} has BVH angles but no skeleton "
            "(positions of BVH motions need the file's HIERARCHY, one root with distinct joint names; "
            "use features 'rotations')"
        )
    rest = motion.skeleton.rest_points()
    extent = rest.max(axis=0) - rest.min(axis=0)
    if extent[UP_AXIS] < extent[2]:
        raise TrainingDataError(
            f"features 'positions': the skeleton of {motion.name!r} spans {extent[2]:.3g} along z and "
            f"{extent[UP_AXIS]:.3g} along y at rest; positions take y as up, as BVH does by convention "
            "(export the file y up, or use features 'rotations')"
        )
    return motion.skeleton


def motion_layouts(motion: Motion, groups: Sequence[Sequence[str]], features: str) -> list[FrameLayout]:
    """:func:`frame_layouts` of ``motion``'s channels and convention, positions posed on
    :func:`pose_skeleton`'s skeleton."""
    tree = pose_skeleton(motion) if features == "positions" else None
    return frame_layouts(motion.channels, groups, motion.euler, features, tree)
