"""Kinematic substructures: presets by name, torso and limbs by a skeleton's shape."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from primitives.data.io.bvh import read_bvh
from primitives.kinematics import CANONICAL
from primitives.represent.substructures import PRESETS, Substructure, default_substructures, symmetric_substructures
from tests.conftest import channels_of, write_bvh


def test_a_bvh_skeleton_no_preset_names_gets_its_torso_and_limbs_by_shape(tmp_path: Path) -> None:
    channels = channels_of(CANONICAL)
    motion = read_bvh(write_bvh(tmp_path / "t.bvh", CANONICAL, channels, np.zeros((2, len(channels))), root="Hips"))
    assert motion.skeleton is not None
    found = default_substructures(motion.bones, motion.skeleton.joint_parents())
    arm = ("lclavicle", "lhumerus", "lradius", "lwrist", "lhand", "lfingers", "lthumb")
    assert (
        found
        == (
            Substructure("torso", ("Hips", "lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head")),
            Substructure("lhipjoint", ("lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes")),
            Substructure("rhipjoint", ("rhipjoint", "rfemur", "rtibia", "rfoot", "rtoes")),
            Substructure("lclavicle", arm),  # the fingers and thumb stay in the arm
            Substructure("rclavicle", tuple("r" + b[1:] for b in arm)),
        )
    )
    # The preset wins where its names are there: the same skeleton's ASF names.
    assert default_substructures((*CANONICAL.names, "root"), CANONICAL.joint_parents()) == PRESETS["cmu"]


def test_limbs_need_a_pair_of_the_same_shape_and_keep_only_joints_with_channels() -> None:
    parents = {
        "mixamorig:Hips": "",
        "mixamorig:Spine": "mixamorig:Hips",
        "mixamorig:LeftArm": "mixamorig:Spine",
        "mixamorig:LeftHand": "mixamorig:LeftArm",
        "mixamorig:RightArm": "mixamorig:Spine",
        "mixamorig:RightHand": "mixamorig:RightArm",
        "mixamorig:Head": "mixamorig:Spine",
    }
    bones = [j for j in parents if j != "mixamorig:RightHand"]  # a joint without channels
    found = symmetric_substructures(parents, bones)
    assert found is not None
    assert [s.name for s in found] == ["torso", "mixamorig_leftarm", "mixamorig_rightarm"]
    assert found[0].bones == ("mixamorig:Hips", "mixamorig:Spine", "mixamorig:Head")
    assert found[2].bones == ("mixamorig:RightArm",)
    # One arm only: no pair, so no limbs, and the default is one group of every joint.
    one_arm = {j: p for j, p in parents.items() if "Right" not in j}
    assert symmetric_substructures(one_arm, list(one_arm)) is None
    assert default_substructures(tuple(one_arm), one_arm) == (Substructure("body", tuple(one_arm)),)
