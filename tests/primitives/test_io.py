"""Readers: ASF/AMC, BVH, CSV, labels files; clear errors naming file and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from primitives.data.io import (
    read_amc,
    read_asf,
    read_bvh,
    read_csv_motion,
    read_motion,
    write_csv_motion,
)
from primitives.data.labels import read_labels
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError
from tests.conftest import write_amc

BONES = [("root", 6), ("lhumerus", 3), ("lradius", 1)]


def test_amc_reads_values_and_channel_order(tmp_path: Path) -> None:
    frames = np.arange(30, dtype=float).reshape(3, 10)
    m = read_amc(write_amc(tmp_path / "a.amc", frames, BONES))
    assert m.n_frames == 3 and m.fps == 120.0
    assert m.channels[:7] == ("root tx", "root ty", "root tz", "root rx", "root ry", "root rz", "lhumerus rx")
    np.testing.assert_allclose(m.values, frames)


def test_amc_fast_path_reads_what_the_line_by_line_reader_reads(tmp_path: Path) -> None:
    from primitives.data.io import asf_amc

    frames = np.random.default_rng(0).normal(scale=50.0, size=(40, 10)).round(6)
    path = write_amc(tmp_path / "r.amc", frames, BONES)
    lines = asf_amc._read_lines(path)
    regular = asf_amc._read_regular_amc(lines, asf_amc.CMU_DOFS)
    assert regular is not None
    np.testing.assert_array_equal(regular[0], frames)
    assert regular[1] == read_amc(path).channels
    # Irregular files (a comment between frames, frames out of order) take the careful reader.
    text = path.read_text(encoding="latin-1").splitlines()
    commented = [*text[:12], "# a note", *text[12:]]
    assert asf_amc._read_regular_amc(commented, asf_amc.CMU_DOFS) is None
    (tmp_path / "c.amc").write_text("\n".join(commented), encoding="latin-1")
    np.testing.assert_array_equal(read_amc(tmp_path / "c.amc").values, frames)
    swapped = [line.replace("lradius", "lhumerus") if i == len(text) - 1 else line for i, line in enumerate(text)]
    assert asf_amc._read_regular_amc(swapped, asf_amc.CMU_DOFS) is None


def test_truncated_amc_names_file_and_line(tmp_path: Path) -> None:
    path = write_amc(tmp_path / "t.amc", np.zeros((3, 10)), BONES)
    text = path.read_bytes().decode("latin-1").splitlines()
    path.write_bytes("\r\n".join(text[:-1]).encode("latin-1"))  # last frame loses a bone
    with pytest.raises(
        MotionFormatError, match=r"t\.amc, line \d+: frame 3 is incomplete: missing bone\(s\) \['lradius'\]"
    ):
        read_amc(path)


def test_amc_value_count_and_nan_errors(tmp_path: Path) -> None:
    path = write_amc(tmp_path / "v.amc", np.zeros((2, 10)), BONES)
    text = path.read_bytes().decode("latin-1").replace("lradius 0.000000", "lradius 0.0 1.0", 1)
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(MotionFormatError, match=r"v\.amc, line 7: bone 'lradius' has 2 values"):
        read_amc(path)
    text = text.replace("lradius 0.0 1.0", "lradius nan")
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(MotionFormatError, match=r"line 7: non-finite value"):
        read_amc(path)


def test_asf_dofs_override_defaults(tmp_path: Path) -> None:
    asf = tmp_path / "s.asf"
    asf.write_text(
        ":version 1.10\n:name test\n:root\n   order TX TY TZ RX RY RZ\n:bonedata\n  begin\n"
        "     id 1\n     name elbow\n     dof rz\n     limits (-10.0 150.0)\n  end\n"
    )
    skeleton = read_asf(asf)
    assert skeleton.dofs["elbow"] == ("rz",) and skeleton.limits["elbow"] == [(-10.0, 150.0)]
    m = read_amc(write_amc(tmp_path / "e.amc", np.ones((2, 7)), [("root", 6), ("elbow", 1)]), skeleton)
    assert m.channels[-1] == "elbow rz"


BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Arm
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 4 5 6 7 8 9
1 2 3 4 5 6 7 8 9
"""


def test_bvh_reads_hierarchy_channels(tmp_path: Path) -> None:
    path = tmp_path / "a.bvh"
    path.write_text(BVH)
    m = read_bvh(path)
    assert m.channels == (
        "Hips tx",
        "Hips ty",
        "Hips tz",
        "Hips rz",
        "Hips rx",
        "Hips ry",
        "Arm rz",
        "Arm rx",
        "Arm ry",
    )
    assert m.euler == "bvh" and m.fps == pytest.approx(30.0, rel=1e-4)


def test_bvh_missing_channel_names_line(tmp_path: Path) -> None:
    path = tmp_path / "m.bvh"
    path.write_text(BVH.replace("1 2 3 4 5 6 7 8 9\n", "1 2 3 4 5 6 7 8\n", 1))  # line 19
    with pytest.raises(MotionFormatError, match=r"m\.bvh, line 19: frame 1 has 8 values, the hierarchy declares 9"):
        read_bvh(path)


def test_csv_round_trip_and_errors(tmp_path: Path) -> None:
    m = Motion(np.random.default_rng(0).normal(size=(5, 2)), ("arm rx", "arm ry"), 60.0)
    write_csv_motion(m, tmp_path / "m.csv")
    back = read_csv_motion(tmp_path / "m.csv")
    assert back.fps == 60.0 and back.channels == m.channels
    np.testing.assert_allclose(back.values, m.values)
    bad = tmp_path / "bad.csv"
    bad.write_text("arm rx,arm ry\n1,2\n3,nan\n")
    with pytest.raises(MotionFormatError, match=r"bad\.csv, line 3: non-finite"):
        read_csv_motion(bad)
    bad.write_text("elbow,arm ry\n1,2\n")
    with pytest.raises(MotionFormatError, match=r"line 1: channel 'elbow' is not of the form"):
        read_csv_motion(bad)


def test_labels_csv_missing_file_names_line(tmp_path: Path) -> None:
    write_amc(tmp_path / "a.amc", np.zeros((4, 10)), BONES)
    labels = tmp_path / "l.csv"
    labels.write_text("file,label,start,end,extra\na.amc,wave,1,4,x\nb.amc,wave,1,2,y\n")
    with pytest.raises(MotionFormatError, match=r"l\.csv, line 3: motion file .*b\.amc.* does not exist"):
        read_labels(labels)
    labels.write_text("file,label\na.amc,wave\n")
    (row,) = read_labels(labels)
    assert row.start is None and row.label == "wave"


def test_unknown_suffix(tmp_path: Path) -> None:
    path = tmp_path / "x.c3d"
    path.write_bytes(b"\0")
    with pytest.raises(MotionFormatError, match=r"unknown motion format '\.c3d'"):
        read_motion(path)


@pytest.mark.mocap
def test_real_cmu_and_hdm05(cmu: Path, hdm05: Path) -> None:
    m = read_motion(cmu / "amc" / "13_30.amc")
    assert m.values.shape == (2465, 62)
    h = read_motion(hdm05 / "amc" / "squat1Reps" / next(p.name for p in (hdm05 / "amc" / "squat1Reps").iterdir()))
    assert h.values.shape[1] == 62 and h.channels == m.channels
