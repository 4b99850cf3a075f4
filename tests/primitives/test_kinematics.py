"""Skeletons and forward kinematics: invariants, known poses, the per-frame path, real skeletons."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from primitives.data.io.asf_amc import read_amc
from primitives.data.io.bvh import read_bvh
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError, TrainingDataError
from primitives.kinematics import CANONICAL, BoneTree, body_frame, bone_ends, frame_bone_ends, read_bone_tree
from primitives.represent.pose import pose_skeleton
from tests.conftest import HDM05, channels_of, need, write_bvh


def _posed(tree: BoneTree, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return bone_ends(tree, Motion(values, channels_of(tree), 120.0))


def test_every_pose_keeps_the_bone_lengths_and_the_one_frame_path_agrees() -> None:
    channels = channels_of(CANONICAL)
    rng = np.random.default_rng(0)
    values = rng.uniform(-170, 170, (20, len(channels)))
    values[:, :3] = rng.normal(0, 1, (20, 3))
    ends, position, _ = _posed(CANONICAL, values)
    names = {b.name: i for i, b in enumerate(CANONICAL.bones)}
    for b, bone in enumerate(CANONICAL.bones):
        start = position if bone.parent == "root" else ends[:, names[bone.parent]]
        np.testing.assert_allclose(np.linalg.norm(ends[:, b] - start, axis=1), bone.length, rtol=1e-12)
    for i in range(3):
        np.testing.assert_allclose(frame_bone_ends(CANONICAL, channels, values[i]), ends[i], atol=1e-12)


def test_the_rest_pose_and_a_bent_elbow_put_the_hand_where_the_geometry_says() -> None:
    channels = channels_of(CANONICAL)
    rest = np.zeros((1, len(channels)))
    ends, _, _ = _posed(CANONICAL, rest)
    at = {b.name: ends[0, i] for i, b in enumerate(CANONICAL.bones)}
    humerus, radius = CANONICAL.bone("lhumerus"), CANONICAL.bone("lradius")
    # At rest the arm is straight along the shoulder axis (a T-pose), the legs below the hips.
    np.testing.assert_allclose(
        at["lradius"] - at["lclavicle"], (humerus.length + radius.length) * np.array([1, 0, 0]), atol=1e-12
    )
    assert at["ltoes"][1] < at["lhipjoint"][1] - 0.8 and at["head"][1] > at["thorax"][1]
    bent = rest.copy()
    bent[0, channels.index("lradius rx")] = 90.0
    ends, _, _ = _posed(CANONICAL, bent)
    elbow, hand = ends[0, CANONICAL.names.index("lhumerus")], ends[0, CANONICAL.names.index("lradius")]
    # Elbow flexion of 90 degrees: the forearm at right angles to the upper arm, the elbow unmoved.
    np.testing.assert_allclose(elbow, at["lhumerus"], atol=1e-12)
    upper, fore = elbow - at["lclavicle"], hand - elbow
    assert abs(np.dot(upper, fore)) < 1e-9 and np.linalg.norm(fore) == pytest.approx(radius.length)


def test_the_body_frame_forgets_where_the_performer_stands_and_faces() -> None:
    channels = channels_of(CANONICAL)
    rng = np.random.default_rng(1)
    values = rng.uniform(-40, 40, (5, len(channels)))
    values[:, [channels.index("root rx"), channels.index("root rz")]] = 0.0  # ry alone: a turn about the vertical
    turned = values.copy()
    turned[:, :3] += [3.0, 0.0, -2.0]  # moved on the floor
    turned[:, channels.index("root ry")] += 75.0  # and turned about the vertical
    a = body_frame(*_posed(CANONICAL, values), unit=CANONICAL.leg_length())
    b = body_frame(*_posed(CANONICAL, turned), unit=CANONICAL.leg_length())
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_retargeting_keeps_the_pose_and_takes_the_lengths() -> None:
    short = BoneTree("short", tuple(type(b)(**{**b.__dict__, "length": b.length * 0.5}) for b in CANONICAL.bones))
    again = short.retargeted(CANONICAL)
    assert again.leg_length() == pytest.approx(short.leg_length())
    ratio = np.array([a.length / c.length for a, c in zip(again.bones, CANONICAL.bones, strict=True)])
    np.testing.assert_allclose(ratio, 0.5)


def test_a_motion_with_joints_the_skeleton_lacks_is_refused_by_name() -> None:
    motion = Motion(np.zeros((2, 2)), ("root rx", "tail rx"), 120.0)
    with pytest.raises(ValueError, match=r"has no bone\(s\) \['tail'\]"):
        bone_ends(CANONICAL, motion)
    bvh = Motion(np.zeros((2, 1)), ("lfemur rx",), 120.0, euler="bvh")
    with pytest.raises(ValueError, match=r"poses 'acclaim' angles, got a motion in the 'bvh' convention"):
        bone_ends(CANONICAL, bvh)


def test_a_broken_asf_is_one_error_naming_the_file(tmp_path: Path) -> None:
    path = tmp_path / "x.asf"
    path.write_text(":bonedata\n  begin\n    name arm\n  end\n:hierarchy\n  begin\n    root arm ghost\n  end\n")
    with pytest.raises(MotionFormatError, match=r"x\.asf.*ghost"):
        read_bone_tree(path)


@pytest.mark.mocap
def test_real_skeletons_read_and_a_squat_keeps_the_feet_on_the_floor() -> None:
    folder = need(HDM05)
    tree = read_bone_tree(folder / "asf" / "HDM_bd.asf")
    assert set(tree.names) == set(CANONICAL.names)
    for bone in ("lfemur", "lhumerus", "rradius", "lfoot"):  # the template's joint axes
        np.testing.assert_allclose(tree.bone(bone).axis, CANONICAL.bone(bone).axis, atol=1e-9)
    clip = sorted((folder / "amc" / "squat1Reps").glob("HDM_bd_*.amc"))[0]
    ends, position, _ = bone_ends(tree, read_amc(clip))
    toes = ends[:, tree.names.index("ltoes"), 1]
    hips = position[:, 1]
    # The body goes down and up while the toes stay where they stand.
    assert np.ptp(hips) > 4 * np.ptp(toes) and np.ptp(hips) > 0.25 * tree.leg_length()


def _canonical_motion(n: int, seed: int) -> tuple[tuple[str, ...], np.ndarray]:
    channels = channels_of(CANONICAL)
    rng = np.random.default_rng(seed)
    values = rng.uniform(-120, 120, (n, len(channels)))
    values[:, :3] = rng.normal(0, 1, (n, 3))
    return channels, values


def test_a_bvh_skeleton_puts_its_joints_where_the_same_poses_asf_bones_end(tmp_path: Path) -> None:
    """The canonical skeleton's random poses written as BVH (joints at the bones' starts, each
    turned by its bone's C M C^T as Z X Y angles) and read back: every joint, end site and the
    root where the ASF forward kinematics put them, to rounding."""
    channels, values = _canonical_motion(30, seed=4)
    motion = read_bvh(write_bvh(tmp_path / "poses.bvh", CANONICAL, channels, values))
    tree = motion.skeleton
    assert tree is not None and tree.root == "Hips" and tree.euler == "bvh"
    bvh_ends, bvh_root, bvh_rotation = bone_ends(tree, motion)
    asf_ends, asf_root, asf_rotation = _posed(CANONICAL, values)
    np.testing.assert_allclose(bvh_root, asf_root, atol=1e-12)
    np.testing.assert_allclose(bvh_rotation, asf_rotation, atol=1e-9)
    at = {b.name: i for i, b in enumerate(tree.bones)}
    for b, bone in enumerate(CANONICAL.bones):
        # Joint K sits where its parent bone ends; a leaf bone ends at its joint's end site.
        if bone.parent != "root":
            np.testing.assert_allclose(
                bvh_ends[:, at[f"{bone.name}.offset"]], asf_ends[:, CANONICAL.names.index(bone.parent)], atol=1e-9
            )
        if f"{bone.name}.end" in at:
            np.testing.assert_allclose(bvh_ends[:, at[f"{bone.name}.end"]], asf_ends[:, b], atol=1e-9)
    body = body_frame(bvh_ends, bvh_root, bvh_rotation, tree.leg_length())
    assert np.all(np.isfinite(body)) and tree.leg_length() > 0.8  # the rest pose's hips above its toes, metres


ARM_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftArm
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftForeArm
    {
      OFFSET 2 0 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 1.5 0 0
      }
    }
  }
  JOINT LeftUpLeg
  {
    OFFSET 0 -0.5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
5 0 0 0 0 0 90 0 0 0 90 0 0 0 0
"""


def test_bvh_angles_turn_the_children_composed_in_the_file_order(tmp_path: Path) -> None:
    path = tmp_path / "arm.bvh"
    path.write_text(ARM_BVH)
    motion = read_bvh(path)
    tree = motion.skeleton
    assert tree is not None
    ends, root, _ = bone_ends(tree, motion)
    at = {b.name: ends[:, i] for i, b in enumerate(tree.bones)}
    # At rest: the arm straight along x from (1, 0, 0), the leg straight down.
    np.testing.assert_allclose(at["LeftArm.offset"][0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(at["LeftForeArm.offset"][0], [3, 0, 0], atol=1e-12)
    np.testing.assert_allclose(at["LeftForeArm.end"][0], [4.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(at["LeftUpLeg.end"][0], [0, -3.5, 0], atol=1e-12)
    assert tree.leg_length() == pytest.approx(3.5)  # no femur or tibia: the rest height over the lowest point
    # Frame 2: moved 5 along x; the shoulder turned 90 about z (the upper arm points up), the
    # elbow's Z 0, Y 90, X 0 (R = Rz Ry Rx): the forearm turns about y to point along -z.
    np.testing.assert_allclose(root[1], [5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(at["LeftArm.offset"][1], [6, 0, 0], atol=1e-12)
    np.testing.assert_allclose(at["LeftForeArm.offset"][1], [6, 2, 0], atol=1e-12)
    np.testing.assert_allclose(at["LeftForeArm.end"][1], [6, 2, -1.5], atol=1e-12)
    np.testing.assert_allclose(at["LeftUpLeg.end"][1], [5, -3.5, 0], atol=1e-12)


def test_a_broken_offset_is_an_error_and_a_hierarchy_of_no_one_skeleton_reads_without_it(tmp_path: Path) -> None:
    path = tmp_path / "bad.bvh"
    path.write_text(ARM_BVH.replace("OFFSET 2 0 0", "OFFSET 2 0"))
    with pytest.raises(MotionFormatError, match=r"bad\.bvh, line 12: OFFSET needs three"):
        read_bvh(path)
    # A name used twice, or a second root: the channels read (rotations), but no skeleton.
    path.write_text(ARM_BVH.replace("JOINT LeftUpLeg", "JOINT LeftArm"))
    twice = read_bvh(path)
    assert twice.skeleton is None and twice.channels.count("LeftArm rz") == 2
    hierarchy, frames = ARM_BVH.split("MOTION\n")
    prop = "ROOT Prop\n{\n  OFFSET 0 0 0\n  CHANNELS 1 Yrotation\n}\n"
    rows = [line + " 7" if line[:1].isdigit() and "Frame" not in line else line for line in frames.splitlines()]
    path.write_text(hierarchy + prop + "MOTION\n" + "\n".join(rows) + "\n")
    two_roots = read_bvh(path)
    assert two_roots.skeleton is None and two_roots.channels[-1] == "Prop ry"
    with pytest.raises(TrainingDataError, match="has BVH angles but no skeleton"):
        pose_skeleton(two_roots)


def test_positions_take_a_bvh_skeleton_only_y_up(tmp_path: Path) -> None:
    path = tmp_path / "arm.bvh"
    path.write_text(ARM_BVH)
    assert pose_skeleton(read_bvh(path)) is not None
    # The same arm exported z up: the leg hangs along -z.
    path.write_text(ARM_BVH.replace("OFFSET 0 -0.5 0", "OFFSET 0 0 -0.5").replace("OFFSET 0 -3 0", "OFFSET 0 0 -3"))
    with pytest.raises(TrainingDataError, match=r"spans 3.5 along z and 0 along y at rest; positions take y as up"):
        pose_skeleton(read_bvh(path))
