"""The canonical skeleton: the CMU/Vicon template with one body's proportions, for everyone.

Every CMU and HDM05 skeleton is the Vicon template: the same bones, hierarchy, degrees of freedom
and joint axes (``axis`` lines), with each performer's bone lengths and a few directions (spine,
clavicles, hips) fitted to where their markers were. The canonical skeleton keeps the template's
hierarchy, dofs and axes and its limb directions, makes the spine, neck and head vertical and the
clavicles and hips symmetric, and takes its lengths from anthropometric proportions of body
height (Winter, "Biomechanics and Motor Control of Human Movement", 4th ed., 2009, table 4.1:
thigh 0.245 H, shank 0.246 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, shoulder width
0.259 H, hip width 0.191 H, shoulder height above the hip 0.288 H, head and neck 0.182 H), for
H = 1.75 m and in metres, a few split between the template's bones (the forearm into radius and
wrist, 2:1; the hand into hand and fingers). Motions without a skeleton of their own (AMC without
its ASF, CSV, ROS 2 JointState) are posed on it, and a performer's own skeleton is retargeted to
its lengths (:meth:`~primitives.kinematics.skeleton.BoneTree.retargeted`), so that two
performers' poses compare without their sizes.
"""

from __future__ import annotations

import numpy as np

from primitives.data.io.asf_amc import CMU_DOFS
from primitives.kinematics.skeleton import Bone, BoneTree

__all__ = ["CANONICAL"]

_H = 1.75


def _unit(*v: float) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float)
    x, y, z = (a / np.linalg.norm(a)).tolist()
    return float(x), float(y), float(z)


def _side(s: str) -> float:
    return 1.0 if s == "l" else -1.0


def _bones() -> tuple[Bone, ...]:
    up = _unit(0, 1, 0)
    out = [
        Bone("lowerback", "root", up, 0.1 * _H, dofs=CMU_DOFS["lowerback"]),
        Bone("upperback", "lowerback", up, 0.1 * _H, dofs=CMU_DOFS["upperback"]),
        Bone("thorax", "upperback", up, 0.088 * _H, dofs=CMU_DOFS["thorax"]),
        Bone("lowerneck", "thorax", up, 0.03 * _H, dofs=CMU_DOFS["lowerneck"]),
        Bone("upperneck", "lowerneck", up, 0.03 * _H, dofs=CMU_DOFS["upperneck"]),
        Bone("head", "upperneck", up, 0.122 * _H, dofs=CMU_DOFS["head"]),
    ]
    for s in "lr":
        x = _side(s)
        out += [
            Bone(f"{s}hipjoint", "root", _unit(0.63 * x, -0.72, 0.28), 0.09 * _H),
            Bone(
                f"{s}femur", f"{s}hipjoint", _unit(0.342 * x, -0.94, 0), 0.245 * _H, (0, 0, 20 * x), CMU_DOFS["lfemur"]
            ),
            Bone(f"{s}tibia", f"{s}femur", _unit(0.342 * x, -0.94, 0), 0.246 * _H, (0, 0, 20 * x), CMU_DOFS["ltibia"]),
            Bone(
                f"{s}foot", f"{s}tibia", _unit(0.143 * x, -0.393, 0.908), 0.08 * _H, (-90, 0, 20 * x), CMU_DOFS["lfoot"]
            ),
            Bone(f"{s}toes", f"{s}foot", _unit(0, 0, 1), 0.035 * _H, (-90, 0, 20 * x), CMU_DOFS["ltoes"]),
            Bone(f"{s}clavicle", "thorax", _unit(0.99 * x, 0.14, 0), 0.1295 * _H, dofs=CMU_DOFS["lclavicle"]),
            Bone(
                f"{s}humerus", f"{s}clavicle", _unit(x, 0, 0), 0.186 * _H, (180, -30 * x, -90 * x), CMU_DOFS["lhumerus"]
            ),
            Bone(f"{s}radius", f"{s}humerus", _unit(x, 0, 0), 0.097 * _H, (180, -30 * x, -90 * x), CMU_DOFS["lradius"]),
            Bone(f"{s}wrist", f"{s}radius", _unit(x, 0, 0), 0.049 * _H, (0, 90 * x, 90 * x), CMU_DOFS["lwrist"]),
            Bone(f"{s}hand", f"{s}wrist", _unit(x, 0, 0), 0.06 * _H, (0, 90 * x, 90 * x), CMU_DOFS["lhand"]),
            Bone(f"{s}fingers", f"{s}hand", _unit(x, 0, 0), 0.048 * _H, (0, 90 * x, 90 * x), CMU_DOFS["lfingers"]),
            Bone(f"{s}thumb", f"{s}wrist", _unit(0.707 * x, 0, 0.707), 0.05 * _H, (-90, 45 * x, 0), CMU_DOFS["lthumb"]),
        ]
    order = {b.name: b for b in out}
    # Parents first: the template's hierarchy.
    names = ["lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes", "rhipjoint", "rfemur", "rtibia", "rfoot", "rtoes",
             "lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head",
             "lclavicle", "lhumerus", "lradius", "lwrist", "lhand", "lfingers", "lthumb",
             "rclavicle", "rhumerus", "rradius", "rwrist", "rhand", "rfingers", "rthumb"]  # fmt: skip
    return tuple(order[n] for n in names)


#: The canonical skeleton (metres, leg length femur + tibia 0.86 m).
CANONICAL = BoneTree("canonical", _bones())
