"""Forward kinematics of an ASF skeleton: joint angles to the end point of every bone.

For every bone in order (parents first) the world rotation is its parent's times ``C M C^T``
(``C`` the bone's axis, ``M`` the rotation of its AMC angles, both composed as Acclaim does:
the first listed angle applied first), and its end point is its start (its parent's end, or the
root's position) plus its length times the rotated rest direction; the root's rotation is its
own ``C M C^T``. :func:`bone_ends` does it for all frames at once, one bone at a time
(:func:`posed` without the checks: the live path of the pose features calls it on each
decision's frames), :func:`frame_bone_ends` for one frame.

:func:`body_frame` expresses the points in a frame that moves with the body but does not turn
with it: the root's position subtracted and its heading (rotation about the vertical) undone,
its tilt kept, lengths in leg lengths (femur + tibia). Where a performer stands and which way
they face then say nothing; what they do remains.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from primitives.data.motion import Motion
from primitives.kinematics.skeleton import BoneTree
from primitives.represent.features import UP_AXIS, euler_matrices

__all__ = ["ROTATION_AXES", "body_frame", "bone_ends", "frame_bone_ends", "heading", "joint_frames", "posed"]

#: A rotation channel's axis (x, y, z as 0, 1, 2) by its dof name.
ROTATION_AXES = {"rx": 0, "ry": 1, "rz": 2}


@cache
def joint_frames(tree: BoneTree) -> tuple[np.ndarray, ...]:
    """Each bone's joint frame ``C`` (3, 3): constant per skeleton, built once (not per decision)."""
    return tuple(euler_matrices(np.array([bone.axis]), (0, 1, 2), "acclaim")[0] for bone in tree.bones)


def _rotations(tree: BoneTree, channels: tuple[str, ...], values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's ``C M C^T`` (n_frames, n_bones, 3, 3), and the root's (n_frames, 3, 3)."""
    index = {c: i for i, c in enumerate(channels)}
    n = values.shape[0]
    local = np.empty((n, len(tree.bones), 3, 3))
    for b, (bone, axis) in enumerate(zip(tree.bones, joint_frames(tree), strict=True)):
        cols = [index[f"{bone.name} {d}"] for d in bone.dofs if f"{bone.name} {d}" in index]
        axes = tuple(ROTATION_AXES[d] for d in bone.dofs if f"{bone.name} {d}" in index)
        motion = euler_matrices(values[:, cols], axes, "acclaim") if cols else np.broadcast_to(np.eye(3), (n, 3, 3))
        local[:, b] = axis @ motion @ axis.T
    present = [d for d in tree.root_dofs if d in ROTATION_AXES and f"{tree.root} {d}" in index]
    root_cols = [index[f"{tree.root} {d}"] for d in present]
    root_axes = tuple(ROTATION_AXES[d] for d in present)
    root = euler_matrices(values[:, root_cols], root_axes, "acclaim") if root_cols else np.tile(np.eye(3), (n, 1, 1))
    return local, root


def _root_position(root: str, channels: tuple[str, ...], values: np.ndarray) -> np.ndarray:
    index = {c: i for i, c in enumerate(channels)}
    out = np.zeros((values.shape[0], 3))
    for k, dof in enumerate(("tx", "ty", "tz")):
        if f"{root} {dof}" in index:
            out[:, k] = values[:, index[f"{root} {dof}"]]
    return out


def posed(tree: BoneTree, channels: tuple[str, ...], values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bone_ends` of frames (n_frames, n_channels) already checked against ``tree``."""
    local, root = _rotations(tree, channels, values)
    position = _root_position(tree.root, channels, values)
    names = {"root": -1} | {bone.name: b for b, bone in enumerate(tree.bones)}
    world = np.empty_like(local)
    ends = np.empty((values.shape[0], len(tree.bones), 3))
    for b, bone in enumerate(tree.bones):
        p = names[bone.parent]
        parent_rotation, start = (root, position) if p < 0 else (world[:, p], ends[:, p])
        world[:, b] = parent_rotation @ local[:, b]
        ends[:, b] = start + bone.length * (world[:, b] @ np.asarray(bone.direction))
    return ends, position, root


def bone_ends(tree: BoneTree, motion: Motion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The end point of every bone in every frame, in the world frame.

    Parameters
    ----------
    tree : BoneTree
    motion : Motion
        Angles in degrees in the skeleton's convention (Acclaim for ASF skeletons, BVH for
        :func:`~primitives.kinematics.skeleton.bvh_tree`'s); channels ``"<bone> <dof>"`` (a
        bone's missing dofs are 0).

    Returns
    -------
    ends : ndarray of shape (n_frames, n_bones, 3)
    root_position : ndarray of shape (n_frames, 3)
    root_rotation : ndarray of shape (n_frames, 3, 3)

    Raises
    ------
    ValueError
        The motion has channels of bones the skeleton lacks, or is not in the skeleton's convention.
    """
    if motion.euler != tree.euler:
        raise ValueError(
            f"the skeleton {tree.name!r} poses {tree.euler!r} angles, got a motion in the {motion.euler!r} convention"
        )
    tree.check_channels(motion.channels)
    return posed(tree, motion.channels, np.asarray(motion.values, dtype=np.float64))


def frame_bone_ends(tree: BoneTree, channels: tuple[str, ...], frame: np.ndarray) -> np.ndarray:
    """:func:`bone_ends` of one frame (n_channels,), checked against ``tree``: (n_bones, 3)."""
    tree.check_channels(channels)
    return posed(tree, channels, np.asarray(frame, dtype=np.float64)[None, :])[0][0]


def heading(root_rotation: np.ndarray) -> np.ndarray:
    """The root's rotation about the vertical axis, (n_frames,) radians: where its forward (z) axis points."""
    forward = root_rotation[..., :, 2]
    return np.arctan2(forward[..., 0], forward[..., 2])


def body_frame(ends: np.ndarray, root_position: np.ndarray, root_rotation: np.ndarray, unit: float = 1.0) -> np.ndarray:
    """Points (n_frames, n_points, 3) relative to the root, its heading undone, in units of ``unit``.

    The heading is undone by the rotation about the vertical (y, ``UP_AXIS``) by minus the
    root's heading, so a performer turned about the vertical gives the same points; the root's
    tilt stays in them.
    """
    if UP_AXIS != 1:
        raise NotImplementedError("body_frame assumes y up (ASF/AMC and BVH)")
    angle = -heading(root_rotation)
    c, s = np.cos(angle), np.sin(angle)
    undo = np.zeros((len(angle), 3, 3))
    undo[:, 0, 0], undo[:, 0, 2], undo[:, 1, 1], undo[:, 2, 0], undo[:, 2, 2] = c, s, 1.0, -s, c
    relative = ends - root_position[:, None, :]
    return np.einsum("nij,npj->npi", undo, relative) / unit
