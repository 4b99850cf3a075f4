"""Skeletons and forward kinematics: joint angles to the positions of the body's joints.

``read_bone_tree`` reads an ASF skeleton, ``CANONICAL`` is the one shipped for motions without
their own, ``bone_ends`` and ``frame_bone_ends`` pose a skeleton (all frames, one frame), and
``body_frame`` gives the points relative to the root with its heading undone.
"""

from __future__ import annotations

from primitives.kinematics.canonical import CANONICAL
from primitives.kinematics.forward import body_frame, bone_ends, frame_bone_ends
from primitives.kinematics.skeleton import Bone, BoneTree, read_bone_tree

__all__ = ["CANONICAL", "Bone", "BoneTree", "body_frame", "bone_ends", "frame_bone_ends", "read_bone_tree"]
