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

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from primitives.errors import MotionFormatError

__all__ = ["Bone", "BoneTree", "read_bone_tree"]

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
        The root's AMC order (``tx ty tz rx ry rz``).
    """

    name: str
    bones: tuple[Bone, ...]
    root_dofs: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")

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
        """Femur plus tibia (the mean of both sides where both exist): the unit of retargeted positions."""
        legs = [
            sum(self.bone(f"{side}{part}").length for part in ("femur", "tibia"))
            for side in "lr"
            if f"{side}femur" in self.names and f"{side}tibia" in self.names
        ]
        return float(np.mean(legs)) if legs else 1.0

    def retargeted(self, lengths: BoneTree) -> BoneTree:
        """This skeleton with the bone lengths of ``lengths`` (scaled to this one's leg length), so
        that two performers' poses compare without their body sizes."""
        scale = self.leg_length() / lengths.leg_length()
        return replace(self, bones=tuple(replace(b, length=lengths.bone(b.name).length * scale) for b in self.bones))

    def check_channels(self, channels: tuple[str, ...]) -> None:
        """Raises ``ValueError`` naming the joints of ``channels`` this skeleton lacks."""
        names = set(self.names) | {"root"}
        missing = sorted({c.split()[0] for c in channels} - names)
        if missing:
            raise ValueError(f"the skeleton {self.name!r} has no bone(s) {missing} of the motion's channels")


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
