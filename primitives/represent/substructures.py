"""Kinematic substructures: named groups of bones embedded separately (paper section 4).

The paper splits the degrees of freedom into left arm, right arm and torso. For full-body
capture (CMU, HDM05) the legs are two more substructures by default: the exercise and HDM05
classes (squat, kick, hop, jog) differ mostly in the legs, which Adonis, with static legs,
did not have. The paper's three groups remain available as the ``cmu-upper`` preset.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = [
    "PRESETS",
    "Substructure",
    "default_substructures",
    "parse_substructures",
    "resolve",
    "symmetric_substructures",
]


@dataclass(frozen=True)
class Substructure:
    """A named group of bones.

    Parameters
    ----------
    name : str
    bones : tuple of str
    """

    name: str
    bones: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ValueError(f"substructure name must be alphanumeric (with _), got {self.name!r}")
        if not self.bones:
            raise ValueError(f"substructure {self.name!r} has no bones")


_CMU_TORSO = ("root", "lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head")
_CMU_LEFT_ARM = ("lclavicle", "lhumerus", "lradius", "lwrist", "lhand")
_CMU_RIGHT_ARM = ("rclavicle", "rhumerus", "rradius", "rwrist", "rhand")

#: Named substructure sets. ``adonis`` matches the synthetic performer and the robot model.
PRESETS: dict[str, tuple[Substructure, ...]] = {
    "cmu": (
        Substructure("torso", _CMU_TORSO),
        Substructure("left_arm", _CMU_LEFT_ARM),
        Substructure("right_arm", _CMU_RIGHT_ARM),
        Substructure("left_leg", ("lfemur", "ltibia", "lfoot")),
        Substructure("right_leg", ("rfemur", "rtibia", "rfoot")),
    ),
    "cmu-upper": (
        Substructure("torso", _CMU_TORSO),
        Substructure("left_arm", _CMU_LEFT_ARM),
        Substructure("right_arm", _CMU_RIGHT_ARM),
    ),
    "adonis": (
        Substructure("torso", ("waist", "neck")),
        Substructure("left_arm", ("lshoulder", "lelbow", "lwrist")),
        Substructure("right_arm", ("rshoulder", "relbow", "rwrist")),
    ),
}


def parse_substructures(text: str) -> tuple[Substructure, ...]:
    """Parse ``"name=bone,bone;name=bone"`` or a preset name.

    Examples
    --------
    >>> [s.name for s in parse_substructures("arms=lhumerus,rhumerus;torso=root")]
    ['arms', 'torso']
    """
    text = text.strip()
    if text in PRESETS:
        return PRESETS[text]
    groups = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        name, sep, bones = part.partition("=")
        if not sep:
            raise ValueError(f"substructures: {part!r} is neither a preset ({', '.join(PRESETS)}) nor 'name=bone,...'")
        groups.append(Substructure(name.strip(), tuple(b.strip() for b in bones.split(",") if b.strip())))
    if not groups:
        raise ValueError("substructures: none given")
    names = [g.name for g in groups]
    if len(set(names)) != len(names):
        raise ValueError(f"substructures: duplicate names in {names}")
    return tuple(groups)


def default_substructures(bones: tuple[str, ...], parents: Mapping[str, str] | None = None) -> tuple[Substructure, ...]:
    """The preset that fits a skeleton's bones; else, given its joints' ``parents``, the torso
    and limbs of :func:`symmetric_substructures`; else one ``body`` group of all bones."""
    present = set(bones)
    for preset in ("cmu", "adonis"):
        if all(set(s.bones) <= present for s in PRESETS[preset]):
            return PRESETS[preset]
    found = symmetric_substructures(parents, bones) if parents else None
    return found or (Substructure("body", tuple(bones)),)


def symmetric_substructures(parents: Mapping[str, str], bones: Sequence[str]) -> tuple[Substructure, ...] | None:
    """A torso and limbs found by the skeleton's shape alone, for skeletons no preset names.

    A limb is the subtree of one of two children of a joint whose subtrees have the same shape
    (the legs at the hips, the arms at the chest; a hand's fingers stay in its arm); the torso is
    the root and every joint in no limb. Each group keeps the joints of ``bones`` (those with
    channels); a limb is named after its first joint.

    Parameters
    ----------
    parents : mapping of str to str
        Each joint's parent joint, ``""`` for the root.
    bones : sequence of str
        The joints that have channels.

    Returns
    -------
    tuple of Substructure, or None
        None when no joint has two children of the same shape.
    """
    children: dict[str, list[str]] = {}
    for joint, parent in parents.items():
        children.setdefault(parent, []).append(joint)
    shape: dict[str, tuple[object, ...]] = {}

    def shape_of(joint: str) -> tuple[object, ...]:
        if joint not in shape:
            shape[joint] = tuple(sorted((shape_of(c) for c in children.get(joint, [])), key=repr))
        return shape[joint]

    def subtree(joint: str) -> list[str]:
        return [joint, *(j for c in children.get(joint, []) for j in subtree(c))]

    have = set(bones)
    torso: list[str] = []
    limbs: list[list[str]] = []
    pending = list(children.get("", []))
    while pending:
        joint = pending.pop(0)
        torso.append(joint)
        kids = children.get(joint, [])
        shapes = [shape_of(c) for c in kids]
        paired = [c for c, sh in zip(kids, shapes, strict=True) if shapes.count(sh) == 2]
        limbs += [subtree(c) for c in paired]
        pending += [c for c in kids if c not in paired]
    if not limbs:
        return None
    groups = [("torso", torso)] + [(re.sub(r"\W", "_", limb[0]).lower(), limb) for limb in limbs]
    kept = [(name, tuple(j for j in joints if j in have)) for name, joints in groups]
    kept = [(name, joints) for name, joints in kept if joints]
    names = [name for name, _ in kept]
    if len(set(names)) != len(names) or not all(name.replace("_", "").isalnum() for name in names):
        return None
    return tuple(Substructure(name, joints) for name, joints in kept)


def resolve(substructures: tuple[Substructure, ...], bones: tuple[str, ...]) -> tuple[Substructure, ...]:
    """Check that every bone of every substructure exists in ``bones``."""
    present = set(bones)
    for s in substructures:
        missing = [b for b in s.bones if b not in present]
        if missing:
            raise ValueError(f"substructure {s.name!r}: the motion has no bone(s) {missing}")
    return substructures
