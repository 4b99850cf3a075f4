"""Features are invariant to Euler ambiguities and to where the performer stands and faces."""

from __future__ import annotations

import numpy as np

from primitives.represent.features import FeatureLayout, euler_matrices

CHANNELS = ("root tx", "root ty", "root tz", "root rx", "root ry", "root rz", "arm rx", "arm ry", "arm rz", "elbow rx")


def test_euler_branch_and_whole_turns_give_the_same_features() -> None:
    layout = FeatureLayout.from_channels(CHANNELS)
    a = np.array([[0, 0, 0, 5, 10, 3, 30.0, 50.0, -70.0, 20.0]])
    b = a.copy()
    b[0, 6:9] = [30 + 180, 180 - 50, -70 + 180]  # the other Euler branch
    c = a.copy()
    c[0, 6:10] += [720, -360, 1080, 360]  # whole-turn offsets, as HDM05 has
    np.testing.assert_allclose(layout.transform(a), layout.transform(b), atol=1e-12)
    np.testing.assert_allclose(layout.transform(a), layout.transform(c), atol=1e-12)


def test_root_translation_and_heading_do_not_matter_tilt_does() -> None:
    layout = FeatureLayout.from_channels(CHANNELS)
    a = np.array([[0, 0, 0, 5, 10, 3, 30.0, 50.0, -70.0, 20.0]])
    moved = a.copy()
    moved[0, :3] = [100, 5, -40]
    # A heading change: rotate the root about the vertical axis, in matrix form.
    r = euler_matrices(a[:, 3:6], (0, 1, 2), "acclaim")[0]
    yaw = euler_matrices(np.array([[0.0, 77.0, 0.0]]), (0, 1, 2), "acclaim")[0]
    turned = yaw @ r
    # Recover Euler angles of turned (R = Rz Ry Rx) to feed as channels.
    ry = np.degrees(-np.arcsin(turned[2, 0]))
    rx = np.degrees(np.arctan2(turned[2, 1], turned[2, 2]))
    rz = np.degrees(np.arctan2(turned[1, 0], turned[0, 0]))
    headed = a.copy()
    headed[0, 3:6] = [rx, ry, rz]
    np.testing.assert_allclose(euler_matrices(headed[:, 3:6], (0, 1, 2), "acclaim")[0], turned, atol=1e-9)
    np.testing.assert_allclose(layout.transform(a), layout.transform(moved), atol=1e-12)
    np.testing.assert_allclose(layout.transform(a), layout.transform(headed), atol=1e-9)
    tilted = a.copy()
    tilted[0, 3] += 30
    assert np.linalg.norm(layout.transform(tilted) - layout.transform(a)) > 0.3


def test_bone_distance_is_the_rotation_angle() -> None:
    layout = FeatureLayout.from_channels(CHANNELS, ("elbow",))
    a = layout.transform(np.zeros((1, 10)))
    b = layout.transform(np.r_[np.zeros(9), 60.0][None, :])
    # ||R1 - R2||_F^2 = 4 (1 - cos theta)
    assert np.isclose(np.sum((a - b) ** 2), 4 * (1 - np.cos(np.radians(60))))
    assert layout.size == 4  # a hinge varies 4 of 9 matrix entries


def test_the_all_bones_path_equals_scipy_rotations_bone_by_bone() -> None:
    """FeatureLayout's Rodrigues product is scipy's Euler rotation, in both conventions and any axis order."""
    rng = np.random.default_rng(3)
    channels = ("root tx", "root ty", "root tz", "root rx", "root ry", "root rz")
    bones = {"a": "rz rx ry", "b": "ry", "c": "rx rz", "d": "ry rx rz"}
    channels += tuple(f"{bone} {dof}" for bone, dofs in bones.items() for dof in dofs.split())
    values = rng.uniform(-400, 400, size=(50, len(channels)))
    for convention in ("acclaim", "bvh"):
        layout = FeatureLayout.from_channels(channels, convention=convention)
        got = layout.transform(values)
        at = 0
        for bone in layout.bones:
            r = euler_matrices(values[:, list(bone.columns)], bone.axes, convention).reshape(len(values), 9)
            want = r[:, [3, 4, 5]] * np.sqrt(2.0) if bone.bone == "root" else r[:, list(bone.entries)]
            np.testing.assert_allclose(got[:, at : at + bone.size], want, atol=1e-12)
            at += bone.size
        assert at == layout.size


def test_any_array_of_frames_gives_the_same_features() -> None:
    """Strided, integer, single-frame and empty inputs all give the features of their frames."""
    rng = np.random.default_rng(4)
    channels = ("root rx", "root ry", "root rz", "a rz", "a rx", "a ry", "b ry")
    layout = FeatureLayout.from_channels(channels)
    wide = rng.uniform(-180, 180, size=(20, 2 * len(channels)))
    strided = wide[:, ::2]
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(layout.transform(strided), layout.transform(strided.copy()))
    whole = np.round(strided).astype(np.int64)
    np.testing.assert_array_equal(layout.transform(whole), layout.transform(whole.astype(np.float64)))
    np.testing.assert_array_equal(layout.transform(strided[3]), layout.transform(strided[3:4]))
    empty = layout.transform(np.zeros((0, len(channels))))
    assert empty.shape == (0, layout.size)
