"""Skeletons and forward kinematics: joint angles to the positions of the body's joints.

``read_bone_tree`` reads an ASF skeleton, ``bvh_tree`` holds a BVH hierarchy in the same terms,
``CANONICAL`` is the one shipped for motions without their own, ``bone_ends`` and
``frame_bone_ends`` pose a skeleton (all frames, one frame), and ``body_frame`` gives the points
relative to the root with its heading undone. The names are imported on first use, so that
reading a BVH file (which builds its skeleton) does not load the forward kinematics and SciPy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from primitives.lazy import lazy_names

if TYPE_CHECKING:
    from primitives.kinematics.canonical import CANONICAL
    from primitives.kinematics.forward import body_frame, bone_ends, frame_bone_ends
    from primitives.kinematics.skeleton import Bone, BoneTree, BvhJoint, bvh_tree, read_bone_tree

_PUBLIC = {
    "CANONICAL": "primitives.kinematics.canonical",
    "Bone": "primitives.kinematics.skeleton",
    "BoneTree": "primitives.kinematics.skeleton",
    "BvhJoint": "primitives.kinematics.skeleton",
    "body_frame": "primitives.kinematics.forward",
    "bone_ends": "primitives.kinematics.forward",
    "bvh_tree": "primitives.kinematics.skeleton",
    "frame_bone_ends": "primitives.kinematics.forward",
    "read_bone_tree": "primitives.kinematics.skeleton",
}


__getattr__, __dir__ = lazy_names(__name__, globals(), _PUBLIC)


__all__ = [
    "CANONICAL",
    "Bone",
    "BoneTree",
    "BvhJoint",
    "body_frame",
    "bone_ends",
    "bvh_tree",
    "frame_bone_ends",
    "read_bone_tree",
]
