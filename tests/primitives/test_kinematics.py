"""Skeletons and forward kinematics: invariants, known poses, the per-frame path, real skeletons."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from primitives.data.io.asf_amc import read_amc
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError
from primitives.kinematics import CANONICAL, BoneTree, body_frame, bone_ends, frame_bone_ends, read_bone_tree
from tests.conftest import HDM05, need


def _channels(tree: BoneTree) -> tuple[str, ...]:
    bones = tuple(f"{b.name} {d}" for b in tree.bones for d in b.dofs)
    return ("root tx", "root ty", "root tz", "root rx", "root ry", "root rz", *bones)


def _posed(tree: BoneTree, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return bone_ends(tree, Motion(values, _channels(tree), 120.0))


def test_every_pose_keeps_the_bone_lengths_and_the_one_frame_path_agrees() -> None:
    channels = _channels(CANONICAL)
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
    channels = _channels(CANONICAL)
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
    channels = _channels(CANONICAL)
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
    with pytest.raises(ValueError, match="takes Acclaim"):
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
