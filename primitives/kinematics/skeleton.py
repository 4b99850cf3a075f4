"""A skeleton's bones as forward kinematics needs them, read from an Acclaim ASF file.

Each bone of an ASF skeleton has a direction (a unit vector in the world frame of the rest
pose), a length, an axis (the orientation of its joint's coordinate frame, Euler angles in
degrees) and its degrees of freedom; its parent is given by the ``:hierarchy``. The AMC angles
of a bone are rotations about its joint frame's axes, so a bone's rotation in the world frame is
``C M C^T`` (``C`` its axis, ``M`` its dof rotation) composed with its parent's.
:class:`BoneTree` holds exactly that, in the order forward kinematics visits the bones
(:mod:`primitives.kinematics.forward`). :mod:`primitives.kinematics.canonical` ships one for
every input without a skeleton of its own (AMC without its ASF, CSV, ROS 2 JointState), and the
trees of real performers are retargeted to its bone lengths so that only the pose is left.

This is not :class:`primitives.data.io.asf_amc.Skeleton`, which holds an ASF's dof lists (what
reading an AMC file needs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from primitives.errors import MotionFormatError

__all__ = ["Bone", "BoneTree", "BvhJoint", "bvh_tree", "read_bone_tree"]

_DOFS = ("rx", "ry", "rz")


@dataclass(frozen=True)
class Bone:
    """One bone of an ASF skeleton.

    Attributes
    ----------
    name : str
    parent : str
        ``"root"`` for the bones that start at the root.
    direction : tuple of float
        Unit vector from the bone's start to its end in the rest pose, world frame.
    length : float
    axis : tuple of float
        The joint frame's orientation, Euler angles in degrees about x, y, z in that order
        (ASF ``axis ... XYZ``).
    dofs : tuple of str
        The rotation dofs of its AMC line (``"rx"``, ``"ry"``, ``"rz"``), in order.
    """

    name: str
    parent: str
    direction: tuple[float, float, float]
    length: float
    axis: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dofs: tuple[str, ...] = ()


@dataclass(frozen=True)
class BoneTree:
    """The bones of a skeleton in an order where every bone comes after its parent.

    Attributes
    ----------
    name : str
    bones : tuple of Bone
    root_dofs : tuple of str
        The root's AMC order (``tx ty tz rx ry rz``), in the order its angles compose as
        Acclaim's (first listed applied first).
    root : str, default="root"
        The joint name of the root's channels (``"root tx"``; a BVH file's root joint, e.g. ``"Hips"``).
    euler : {"acclaim", "bvh"}, default="acclaim"
        The Euler convention of the motions it poses (:func:`bvh_tree`'s trees: ``"bvh"``).
    """

    name: str
    bones: tuple[Bone, ...]
    root_dofs: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root: str = "root"
    euler: Literal["acclaim", "bvh"] = "acclaim"

    def __post_init__(self) -> None:
        seen = {"root"}
        for bone in self.bones:
            if bone.parent not in seen:
                raise ValueError(f"bone {bone.name!r} comes before its parent {bone.parent!r}")
            if bone.name in seen:
                raise ValueError(f"bone {bone.name!r} appears twice")
            norm = float(np.linalg.norm(bone.direction))
            if not np.isfinite(bone.length) or bone.length < 0 or abs(norm - 1.0) > 1e-3:
                raise ValueError(f"bone {bone.name!r}: length {bone.length} and |direction| {norm:.4f} (must be 1)")
            unknown = [d for d in bone.dofs if d not in _DOFS]
            if unknown:
                raise ValueError(f"bone {bone.name!r} has dofs {unknown}; only rotations are bone dofs")
            seen.add(bone.name)

    @property
    def names(self) -> tuple[str, ...]:
        """The bones' names, in order."""
        return tuple(b.name for b in self.bones)

    def bone(self, name: str) -> Bone:
        """The bone called ``name``."""
        for b in self.bones:
            if b.name == name:
                return b
        raise KeyError(f"no bone {name!r} in skeleton {self.name!r}")

    def leg_length(self) -> float:
        """The unit of posed positions: femur plus tibia (the mean of both sides where both
        exist); for a BVH skeleton or one without them, the rest pose's height of the root above
        its lowest point (1 if that is not positive)."""
        legs = [
            sum(self.bone(f"{side}{part}").length for part in ("femur", "tibia"))
            for side in "lr"
            if f"{side}femur" in self.names and f"{side}tibia" in self.names
        ]
        if legs and self.euler == "acclaim":
            return float(np.mean(legs))
        drop = -float(self.rest_points()[:, 1].min())
        return drop if drop > 0 else 1.0

    def rest_points(self) -> np.ndarray:
        """The root (first row, the origin) and every bone's end in the rest pose, (n_bones + 1, 3).

        At rest every ``C M C^T`` is the identity: an end is its start plus length times direction.
        """
        at = {"root": np.zeros(3)}
        for bone in self.bones:
            at[bone.name] = at[bone.parent] + bone.length * np.asarray(bone.direction)
        return np.array(list(at.values()))

    def points(self, group: Sequence[str]) -> tuple[tuple[str, ...], str]:
        """The bones whose ends give a substructure's positions, and the bone whose end is their
        base (``"root"``: the root's position).

        For an ASF skeleton, the group's own bones (the root aside) and the parent of the first;
        for a BVH skeleton, the offsets of length > 0 that hang from the group's joints (the
        positions those joints' rotations move), based at the joint of the first.
        """
        bones = [self.root_bone(b) for b in group]
        if self.euler == "acclaim":
            own = tuple(b for b in bones if b != "root")
            return own, (self.bone(own[0]).parent if own else "root")
        moved = set(bones)
        hanging = tuple(b.name for b in self.bones if b.parent in moved and not b.dofs and b.length > 0)
        return hanging, (self.bone(hanging[0]).parent if hanging else "root")

    def joint_parents(self) -> dict[str, str]:
        """Each joint's parent joint, ``""`` for the root (:attr:`root`), by the names its
        channels use: an ASF skeleton's bones, a BVH skeleton's joints."""
        out = {self.root: ""}
        if self.euler == "acclaim":
            return out | {b.name: (self.root if b.parent == "root" else b.parent) for b in self.bones}
        offsets = {b.name: b.parent for b in self.bones if b.name.endswith(".offset")}
        for bone in self.bones:
            parent = offsets.get(f"{bone.name}.offset")
            if parent is not None:
                out[bone.name] = self.root if parent == "root" else parent
        return out

    def root_bone(self, joint: str) -> str:
        """``"root"`` for the root's joint name (:attr:`root`), else ``joint``."""
        return "root" if joint == self.root else joint

    def retargeted(self, lengths: BoneTree) -> BoneTree:
        """This skeleton with the bone lengths of ``lengths`` (scaled to this one's leg length), so
        that two performers' poses compare without their body sizes."""
        scale = self.leg_length() / lengths.leg_length()
        return replace(self, bones=tuple(replace(b, length=lengths.bone(b.name).length * scale) for b in self.bones))

    def check_channels(self, channels: tuple[str, ...]) -> None:
        """Raises ``ValueError`` naming the joints of ``channels`` this skeleton lacks."""
        names = set(self.names) | {self.root}
        missing = sorted({c.split()[0] for c in channels} - names)
        if missing:
            raise ValueError(f"the skeleton {self.name!r} has no bone(s) {missing} of the motion's channels")


@dataclass(frozen=True)
class BvhJoint:
    """One joint of a BVH ``HIERARCHY``.

    Attributes
    ----------
    name : str
    parent : str
        ``""`` for the root.
    offset : tuple of float
        From the parent joint, in the parent's frame (``OFFSET``).
    rotations : tuple of str
        Its rotation channels as dofs (``"rz"``, ``"rx"``, ...), in the file's order.
    end : tuple of float or None
        The offset of its ``End Site``, if it has one.
    """

    name: str
    parent: str
    offset: tuple[float, float, float]
    rotations: tuple[str, ...] = ()
    end: tuple[float, float, float] | None = None


def _segment(name: str, parent: str, offset: tuple[float, float, float]) -> Bone:
    length = float(np.linalg.norm(offset))
    direction = tuple(float(v) / length for v in offset) if length > 0 else (0.0, 1.0, 0.0)
    return Bone(name, parent, direction, length)  # type: ignore[arg-type]


def bvh_tree(name: str, joints: Sequence[BvhJoint]) -> BoneTree:
    """A BVH hierarchy as a :class:`BoneTree` (the module docstring says how), parents first.

    Parameters
    ----------
    name : str
    joints : sequence of BvhJoint
        The root first, every joint after its parent (a BVH file's order).

    Raises
    ------
    ValueError
        Naming the joint, when the first is not the only root, a parent comes later, or a
        rotation is not ``rx``/``ry``/``rz``.
    """
    if not joints or joints[0].parent:
        raise ValueError("joints must start with the root (a joint without a parent)")
    root = joints[0]
    bones: list[Bone] = []
    for joint in joints[1:]:
        if not joint.parent:
            raise ValueError(f"joint {joint.name!r} is a second root")
        parent = "root" if joint.parent == root.name else joint.parent
        bones.append(_segment(f"{joint.name}.offset", parent, joint.offset))
        bones.append(Bone(joint.name, f"{joint.name}.offset", (0.0, 1.0, 0.0), 0.0, dofs=joint.rotations[::-1]))
    for joint in joints:
        if joint.end is not None:
            bones.append(_segment(f"{joint.name}.end", "root" if joint is root else joint.name, joint.end))
    dofs = ("tx", "ty", "tz", *root.rotations[::-1])
    return BoneTree(name, tuple(bones), dofs, root=root.name, euler="bvh")


def read_bone_tree(path: str | Path) -> BoneTree:
    """The bones of an Acclaim ASF file, in the order of its ``:hierarchy`` (parents first).

    Raises
    ------
    MotionFormatError
        Naming the file and line, when a bone lacks its direction or length, or the hierarchy
        names a bone that is not defined.
    """
    path = Path(path)
    try:
        lines = path.read_bytes().decode("latin-1").splitlines()
    except OSError as error:
        raise MotionFormatError(path, f"cannot be read ({error.strerror})") from None
    fields: dict[str, dict[str, list[str]]] = {}
    parents: dict[str, str] = {}
    order: list[str] = []
    root_dofs: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    section, bone = "", None
    for number, raw in enumerate(lines, start=1):
        words = raw.split()
        if not words or words[0].startswith("#"):
            continue
        if words[0].startswith(":"):
            section = words[0][1:].lower()
            continue
        key = words[0].lower()
        if section == "root" and key == "order":
            root_dofs = tuple(w.lower() for w in words[1:])
        elif section == "bonedata":
            if key == "begin":
                bone = None
            elif key == "name":
                bone = words[1]
                fields[bone] = {}
            elif bone is not None and key in ("direction", "length", "axis", "dof"):
                fields[bone][key] = words[1:]
        elif section == "hierarchy" and key not in ("begin", "end"):
            for child in words[1:]:
                if child not in fields:
                    raise MotionFormatError(path, f"the hierarchy names bone {child!r}, which is not defined", number)
                parents[child] = words[0]
                order.append(child)
    bones = []
    for name in order:
        f = fields[name]
        try:
            direction = tuple(float(v) for v in f["direction"][:3])
            length = float(f["length"][0])
            axis = tuple(float(v) for v in f.get("axis", ["0", "0", "0"])[:3])
        except (KeyError, IndexError, ValueError):
            raise MotionFormatError(path, f"bone {name!r} needs a direction, a length and an axis") from None
        dofs = tuple(d.lower() for d in f.get("dof", []) if d.lower() in _DOFS)
        bones.append(Bone(name, parents[name], direction, length, axis, dofs))  # type: ignore[arg-type]
    try:
        return BoneTree(str(path.stem), tuple(bones), root_dofs)
    except ValueError as error:
        raise MotionFormatError(path, str(error)) from None
