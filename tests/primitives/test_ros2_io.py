"""ROS 2 recordings: JointState CDR, MCAP files and rosbag2 folders in and out, as motions."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from primitives.data.io import read_motion
from primitives.data.io.ros2 import (
    JOINT_STATE,
    JointStateError,
    channel_of,
    decode_joint_state,
    encode_joint_state,
    joint_name,
    read_ros2,
    typestore,
    write_mcap,
    write_rosbag2,
)
from primitives.data.labels import read_labels
from primitives.data.loading import load_labeled, load_motions
from primitives.data.motion import Motion
from primitives.errors import MotionFormatError


def small_motion(n: int = 50, euler: str = "acclaim") -> Motion:
    rng = np.random.default_rng(0)
    channels = ("root tx", "root ty", "root rx", "lhumerus rx", "lhumerus rz", "lradius rx")
    values = rng.uniform(-170, 170, size=(n, len(channels)))
    return Motion(values, channels, 120.0, "small", euler)  # type: ignore[arg-type]


def write_with_mcap_library(motion: Motion, path: Path, start: float, order: list[int]) -> None:
    """An MCAP written the way other ROS 2 tools write it: the mcap library, ros2msg schema,
    CDR from rosbags, another joint order, absolute stamps, no metadata of this project."""
    from mcap.writer import Writer

    store = typestore()
    definition = store.generate_msgdef(JOINT_STATE, ros_version=2)[0]
    names = [joint_name(motion.channels[j]) for j in order]
    rotation = np.array([motion.channels[j].split()[1].startswith("r") for j in order])
    types = store.types
    with path.open("wb") as handle:
        writer = Writer(handle)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(name=JOINT_STATE, encoding="ros2msg", data=definition.encode())
        channel = writer.register_channel(topic="/mocap/joint_states", message_encoding="cdr", schema_id=schema)
        for i, row in enumerate(motion.values[:, order]):
            ns = round(start * 1e9) + round(i * 1e9 / motion.fps)
            stamp = types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            message = types[JOINT_STATE](
                header=types["std_msgs/msg/Header"](stamp=stamp, frame_id="mocap"),
                name=names,
                position=np.where(rotation, np.radians(row), row),
                velocity=np.zeros(len(names)),
                effort=np.zeros(0),
            )
            writer.add_message(
                channel, log_time=ns, publish_time=ns, data=bytes(store.serialize_cdr(message, JOINT_STATE))
            )
        writer.finish()


def assert_close(a: object, b: object, where: str = "manifest") -> None:
    """Equal structures, floats to 1e-9 relative."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_close(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list | tuple) and isinstance(b, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_close(x, y, f"{where}[{i}]")
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12), where
    else:
        assert a == b, where


def test_joint_names_are_channels_with_an_underscore() -> None:
    assert joint_name("lhumerus rx") == "lhumerus_rx"
    assert channel_of("lhumerus_rx") == "lhumerus rx"
    assert channel_of("shoulder_pan_joint") is None
    assert channel_of("rx") is None


def test_cdr_round_trip_and_what_is_not_a_joint_state() -> None:
    payload = encode_joint_state(["a_rx", "b_ty"], np.array([0.5, -2.0]), 12.25)
    sample = decode_joint_state(payload)
    assert sample.names == ("a_rx", "b_ty") and np.array_equal(sample.positions, [0.5, -2.0])
    assert sample.stamp == pytest.approx(12.25, abs=1e-9)
    store = typestore()
    string = bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="hello"), "std_msgs/msg/String"))
    for bad in (os.urandom(64), payload[:-5], b"", string):
        with pytest.raises(JointStateError) as error:
            decode_joint_state(bad)
        assert error.value.reason == "cdr"
    types = store.types
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="")
    short = types[JOINT_STATE](
        header=header, name=["a_rx", "b_rx"], position=np.array([1.0]), velocity=np.zeros(0), effort=np.zeros(0)
    )
    with pytest.raises(JointStateError) as error:
        decode_joint_state(bytes(store.serialize_cdr(short, JOINT_STATE)))
    assert error.value.reason == "joint_lengths"
    with pytest.raises(JointStateError) as error:
        decode_joint_state(encode_joint_state(["a_rx"], np.array([np.nan]), 1.0))
    assert error.value.reason == "non_finite"


@pytest.mark.parametrize("euler", ["acclaim", "bvh"])
def test_mcap_round_trip_keeps_values_rate_and_convention(tmp_path: Path, euler: str) -> None:
    motion = small_motion(euler=euler)
    write_mcap(motion, tmp_path / "m.mcap")
    back = read_motion(tmp_path / "m.mcap")
    assert back.channels == motion.channels and back.fps == 120.0 and back.euler == euler
    np.testing.assert_allclose(back.values, motion.values, rtol=0, atol=1e-12)


def test_rosbag2_folder_round_trip_with_absolute_stamps(tmp_path: Path) -> None:
    motion = small_motion()
    write_rosbag2(motion, tmp_path / "bag", start=1.7e9)
    assert (tmp_path / "bag" / "metadata.yaml").is_file()
    back = read_motion(tmp_path / "bag")
    assert back.fps == 120.0
    np.testing.assert_allclose(back.values, motion.values, rtol=0, atol=1e-12)
    with pytest.raises(MotionFormatError, match="exists"):
        write_rosbag2(motion, tmp_path / "bag")
    # A folder of recordings gives one motion per bag, not one per file inside it.
    assert len(load_motions([tmp_path])) == 1


def test_an_mcap_of_another_writer_reads_by_name_and_stamp(tmp_path: Path) -> None:
    motion = small_motion()
    order = [3, 0, 5, 1, 4, 2]
    write_with_mcap_library(motion, tmp_path / "other.mcap", start=1_765_000_000.5, order=order)
    back = read_ros2(tmp_path / "other.mcap")
    assert back.fps == 120.0 and back.euler == "acclaim"
    by_name = back.select(motion.channels)
    np.testing.assert_allclose(by_name.values, motion.values, rtol=0, atol=1e-12)
    with pytest.raises(MotionFormatError, match="no sensor_msgs/msg/JointState topic '/joint_states'"):
        read_ros2(tmp_path / "other.mcap", "/joint_states")


def test_irregular_stamps_are_resampled_and_bad_recordings_named(tmp_path: Path) -> None:
    from mcap.writer import Writer

    store = typestore()

    def write(path: Path, stamps: list[float], names: list[list[str]] | None = None) -> Path:
        with path.open("wb") as handle:
            w = Writer(handle)
            w.start(profile="ros2")
            schema = w.register_schema(
                JOINT_STATE, "ros2msg", store.generate_msgdef(JOINT_STATE, ros_version=2)[0].encode()
            )
            channel = w.register_channel("/joint_states", "cdr", schema)
            for i, t in enumerate(stamps):
                joint = names[i] if names else ["a_rx"]
                # Log times in recording order; the header stamps are what the test varies.
                payload = encode_joint_state(joint, np.array([t] * len(joint)), t)
                w.add_message(channel, i * 10**7 + 1, payload, i * 10**7 + 1)
            w.finish()
        return path

    # A ramp of 1 rad/s sampled unevenly comes back on the uniform grid, still a ramp.
    stamps = [0.0, 0.01, 0.03, 0.031, 0.04, 0.05]
    back = read_ros2(write(tmp_path / "uneven.mcap", stamps))
    assert back.fps == pytest.approx(100.0)
    np.testing.assert_allclose(back.values[:, 0], np.degrees(np.arange(6) / 100.0), atol=1e-9)
    with pytest.raises(MotionFormatError, match="stamps do not increase"):
        read_ros2(write(tmp_path / "back.mcap", [0.0, 0.02, 0.01]))
    with pytest.raises(MotionFormatError, match="not '<bone>_<dof>'"):
        read_ros2(write(tmp_path / "names.mcap", [0.0, 0.1], [["elbow"], ["elbow"]]))
    with pytest.raises(MotionFormatError, match="other joints"):
        read_ros2(write(tmp_path / "change.mcap", [0.0, 0.1], [["a_rx"], ["b_rx"]]))
    with pytest.raises(MotionFormatError, match="1 JointState message"):
        read_ros2(write(tmp_path / "one.mcap", [0.0]))
    (tmp_path / "junk.mcap").write_bytes(os.urandom(100))
    with pytest.raises(MotionFormatError, match="not a readable rosbag2 or MCAP"):
        read_ros2(tmp_path / "junk.mcap")


def test_labels_rows_give_time_ranges_and_topics(tmp_path: Path) -> None:
    motion = small_motion(n=240)
    write_mcap(motion, tmp_path / "m.mcap", topic="/perf/joint_states")
    (tmp_path / "labels.csv").write_text(
        "file,label,start,end,start_time,end_time,topic\n"
        "m.mcap,a,1,60,,,/perf/joint_states\n"
        "m.mcap,b,,,0.5,1.25,/perf/joint_states\n"
    )
    rows = read_labels(tmp_path / "labels.csv")
    assert rows[1].seconds == (0.5, 1.25) and rows[1].topic == "/perf/joint_states"
    data = load_labeled(tmp_path / "labels.csv")
    assert len(data.motions) == 1
    assert [(r.start, r.stop) for r in data.ranges] == [(0, 60), (60, 150)]
    (tmp_path / "bad.csv").write_text("file,label,start_time,end_time\nm.mcap,a,2,1\n")
    with pytest.raises(MotionFormatError, match="bad time range"):
        read_labels(tmp_path / "bad.csv")


def cli(*args: str | Path) -> int:
    """``primitives ARGS`` in this process (its exit status)."""
    from primitives.cli.main import main

    return main([str(a) for a in args])


def test_convert_command_writes_each_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from primitives.data.io import write_csv_motion

    write_csv_motion(small_motion(), tmp_path / "in.csv")
    assert cli("convert", tmp_path / "in.csv", tmp_path / "out.mcap") == 0
    assert cli("convert", tmp_path / "out.mcap", tmp_path / "bag") == 0
    assert cli("convert", tmp_path / "bag", tmp_path / "back.csv") == 0
    np.testing.assert_allclose(read_motion(tmp_path / "back.csv").values, small_motion().values, atol=1e-9)
    capsys.readouterr()
    assert cli("convert", tmp_path / "in.csv", tmp_path / "out.bvh") == 2
    assert "write .csv, .mcap, or a rosbag2 folder" in capsys.readouterr().err
    assert cli("convert", tmp_path / "missing.amc", tmp_path / "x.csv") == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.mocap
def test_cmu_trial_as_mcap_trains_and_evaluates_as_the_amc(
    cmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from primitives.training.trainer import train
    from primitives.vocab.arrays import flatten

    amc = cmu / "amc" / "13_29.amc"
    assert cli("convert", amc, tmp_path / "13_29.mcap") == 0
    original = read_motion(amc)
    write_with_mcap_library(
        original, tmp_path / "direct.mcap", 1_765_000_000.0, list(range(len(original.channels)))[::-1]
    )
    converted, direct = (
        read_motion(tmp_path / "13_29.mcap"),
        read_motion(tmp_path / "direct.mcap").select(original.channels),
    )
    # Both recordings give the AMC's motion, and the same bits as each other: what trains on one
    # trains on the other.
    assert converted.fps == direct.fps == original.fps and converted.euler == direct.euler == original.euler
    np.testing.assert_allclose(converted.values, original.values, rtol=0, atol=1e-11)
    assert np.array_equal(converted.values, direct.values)

    rows = [r for r in (cmu / "segments.csv").read_text().splitlines()[1:] if r.startswith("amc/13_29")][:2]

    def labels(name: str, target: str) -> Path:
        path = tmp_path / name
        path.write_text("file,label,start,end\n" + "\n".join(r.replace("amc/13_29.amc", target) for r in rows) + "\n")
        return path

    vocabularies = []
    for name, target in (("amc.csv", str(amc)), ("mcap.csv", "13_29.mcap")):
        data = load_labeled(labels(name, target))
        vocabularies.append(train(data.motions, data.ranges))
    a, b = (flatten(v.parts()) for v in vocabularies)
    assert a.keys() == b.keys()
    for key in a:
        if a[key].dtype.kind == "f":
            np.testing.assert_allclose(a[key], b[key], rtol=1e-7, atol=1e-7, err_msg=key)
        else:
            assert np.array_equal(a[key], b[key]), key
    manifests = [v.manifest.model_dump(exclude={"created", "motions"}) for v in vocabularies]
    assert_close(manifests[0], manifests[1])
    assert [m.n_frames for m in vocabularies[0].manifest.motions] == [
        m.n_frames for m in vocabularies[1].manifest.motions
    ]

    # evaluate --vocab on a labels CSV that points at the MCAP (frames, or seconds) gives the AMC's figures.
    vocab_file = vocabularies[0].save(tmp_path / "v.vocab")
    (tmp_path / "seconds.csv").write_text(
        "file,label,start_time,end_time\n"
        + "\n".join(
            f"13_29.mcap,{r.split(',')[1]},{(int(r.split(',')[2]) - 1) / 120},{int(r.split(',')[3]) / 120}"
            for r in rows
        )
        + "\n"
    )
    figures = []
    capsys.readouterr()
    for name in ("amc.csv", "mcap.csv", "seconds.csv"):
        assert cli("evaluate", "--vocab", vocab_file, "--test", tmp_path / name, "--json") == 0
        result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        figures.append({k: v for k, v in result.items() if "_ms" not in k})
    assert figures[0] == figures[1] == figures[2]
    assert figures[0]["n_test"] == len(rows)
