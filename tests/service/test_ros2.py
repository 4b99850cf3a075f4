"""ROS 2 JointState frames: rmw_zenoh keys and attachments, joint names to channels, the service path.

No ROS installation is needed: the CDR comes from ``rosbags``' serializer, the transport is a real
Zenoh session on loopback publishing on rmw_zenoh's keys.
"""

from __future__ import annotations

import os
import re
import time

import numpy as np
import pytest
import zenoh

from primitives.data.io.ros2 import JOINT_STATE, encode_joint_state, joint_name, typestore
from primitives.data.synthetic import perform
from primitives.vocab.vocabulary import Vocabulary
from service import keys
from service.codec import encode
from service.ingest import Ingest
from service.node import ServiceNode
from service.ros2 import JOINT_STATE_KEY, Attachment, JointMap, dds_type_name, rmw_key
from service.schemas import ActionEvent, ErrorReport, Frame, layout_id
from service.settings import PipelineSettings, ServiceSettings
from tests.service.conftest import wait_for_match
from tests.service.test_node import _status, assert_matches_offline, frame_labels_from_events, offline_labels

CHANNELS = ("lhumerus rx", "lhumerus rz", "root tx")


def radians_of(channels: tuple[str, ...] | list[str], row: np.ndarray) -> np.ndarray:
    rotation = np.array([c.split()[1].startswith("r") for c in channels])
    return np.where(rotation, np.radians(row), row)


def test_rmw_zenoh_keys_and_attachment() -> None:
    key = rmw_key("/joint_states", JOINT_STATE)
    assert re.fullmatch(r"0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_[0-9a-f]{64}", key)
    assert rmw_key("/ns/joint_states", JOINT_STATE, 7).startswith("7/ns/joint_states/")
    assert zenoh.KeyExpr(JOINT_STATE_KEY).intersects(zenoh.KeyExpr(key))
    assert dds_type_name("std_msgs/msg/String") == "std_msgs::msg::dds_::String_"
    for bad in ("", "/", "a//b", "a/*"):
        with pytest.raises(ValueError):
            rmw_key(bad, JOINT_STATE)
    with pytest.raises(ValueError, match="domain"):
        rmw_key("/x", JOINT_STATE, 300)
    attachment = Attachment(42, 1_765_000_000_000_000_000, bytes(range(16)))
    assert len(attachment.encode()) == 32 and Attachment.decode(attachment.encode()) == attachment
    assert Attachment.decode(None) is None and Attachment.decode(b"\x00" * 31) is None


def test_joint_map_orders_converts_renames_and_refuses() -> None:
    joints = JointMap(CHANNELS)
    names = ("root_tx", "lhumerus_rz", "lhumerus_rx")
    got = joints.values(names, np.array([3.0, np.pi / 2, -np.pi]))
    assert isinstance(got, np.ndarray)
    np.testing.assert_allclose(got, [-180.0, 90.0, 3.0])  # degrees for rotations, translations as sent
    assert "not in the vocabulary" in str(joints.values(("root_tx", "lhumerus_rz", "elbow"), np.zeros(3)))
    assert "lacks 1 vocabulary channel" in str(joints.values(("root_tx", "lhumerus_rz"), np.zeros(2)))
    assert "repeats channel" in str(
        joints.values(("root_tx", "lhumerus_rz", "lhumerus_rx", "lhumerus_rx"), np.zeros(4))
    )
    renamed = JointMap(CHANNELS, {"shoulder_pitch": "lhumerus rx", "finger": None})
    got = renamed.values(("finger", "shoulder_pitch", "lhumerus_rz", "root_tx"), np.array([9.0, 0.5, 0.0, 1.0]))
    assert isinstance(got, np.ndarray)
    np.testing.assert_allclose(got, [np.degrees(0.5), 0.0, 1.0])
    bounded = JointMap(CHANNELS, max_layouts=1)
    assert isinstance(bounded.values(names, np.zeros(3)), np.ndarray)
    assert "too many joint name lists" in str(bounded.values(names[::-1], np.zeros(3)))


def test_ingest_counts_every_bad_joint_state_by_reason(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    ingest = Ingest(vocab, PipelineSettings())
    names = [joint_name(c) for c in vocab.channels]
    good = encode_joint_state(names, np.zeros(len(names)), 1.0)
    store = typestore()
    string = bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="x" * 40), "std_msgs/msg/String"))
    bad = {
        "cdr": [os.urandom(80), good[: len(good) // 2], b"", string],
        "joint_names": [encode_joint_state(["nope_rx", *names[1:]], np.zeros(len(names)), 1.0),
                        encode_joint_state(names[:-1], np.zeros(len(names) - 1), 1.0)],
        "non_finite": [encode_joint_state(names, np.full(len(names), np.inf), 1.0)],
        "out_of_range": [encode_joint_state(names, np.full(len(names), 1e4), 1.0)],
    }  # fmt: skip
    for reason, payloads in bad.items():
        for payload in payloads:
            got = ingest.push_joint_state("robot-arm", payload)
            assert got.pipeline is None and [e.reason for e in got.errors] == [reason], (reason, got.errors)
    assert ingest.rejected == {reason: len(p) for reason, p in bad.items()}
    assert ingest.push_joint_state("robot-arm", good).errors == [] and ingest.frames == 1
    strict = Ingest(vocab, PipelineSettings(), ros2_seq="attachment")
    assert [e.reason for e in strict.push_joint_state("x", good).errors] == ["schema"]


def test_sequence_numbers_come_from_the_attachment_or_the_stamp(synthetic_vocab: Vocabulary) -> None:
    vocab = synthetic_vocab
    names = [joint_name(c) for c in vocab.channels]
    fps = vocab.manifest.fps
    now = PipelineSettings(reorder=0)  # no frame waits: every gap is counted at once
    auto, stamp = Ingest(vocab, now), Ingest(vocab, now, ros2_seq="stamp")
    gid = Attachment.new_gid()
    for i in (0, 1, 1, 3):  # a duplicate, then a gap of one frame
        payload = encode_joint_state(names, np.zeros(len(names)), 100.0 + 5 * i / fps)
        attachment = Attachment(i, 0, gid).encode()
        auto.push_joint_state("a", payload, attachment)
        stamp.push_joint_state("a", payload, attachment)
    # By attachment: the duplicate and the gap are seen; by stamp (5 frames per step) the gaps are larger.
    assert auto.rejected["duplicate"] == 1 and auto.rejected["gap"] == 1
    assert stamp.rejected["duplicate"] == 1 and stamp.rejected["gap"] == 4 + 9


def send_joint_states(session: zenoh.Session, key: str, channels: list[str], values: np.ndarray, fps: float) -> None:
    from clients.stream import stream_joint_states

    probe = session.declare_publisher(key)
    wait_for_match(probe)
    probe.undeclare()
    stream_joint_states(session, key, values, channels, fps, speed=0, start=0.0, start_seq=0)


def test_a_joint_state_stream_is_recognized_as_the_native_one(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, collector
) -> None:
    vocab = synthetic_vocab
    motion = perform(seed=5).motion
    settings = ServiceSettings(listen=[endpoint], ros2_joint_states=JOINT_STATE_KEY, ros2_performer="key:1")
    node = ServiceNode(vocab, settings, "test").start()
    try:
        session = client()
        actions, errors = collector(), collector()
        subs = [
            session.declare_subscriber(keys.actions(performer="joint_states"), actions),
            session.declare_subscriber(keys.errors(), errors),
        ]
        time.sleep(0.3)
        key = rmw_key("/joint_states", JOINT_STATE)
        # Bad CDR first, on the same key: counted, and the stream after it is untouched.
        junk = session.declare_publisher(key)
        wait_for_match(junk)
        names = [joint_name(c) for c in vocab.channels]
        for payload in (os.urandom(100), b"\x00\x01\x00\x00", encode_joint_state(names[:3], np.zeros(3), 0.0)):
            junk.put(payload)
        junk.undeclare()
        # Shuffled joint order, as a robot driver might send it.
        order = np.random.default_rng(1).permutation(len(vocab.channels))
        channels = [vocab.channels[i] for i in order]
        send_joint_states(session, key, channels, motion.values[:, order], motion.fps)
        assert node.wait_idle(60, received=motion.n_frames + 3)
        assert_matches_offline(actions, vocab, motion.values)
        assert errors.wait(lambda items: len(items) >= 3)
        assert sorted(e.reason for e in errors.items if isinstance(e, ErrorReport)) == ["cdr", "cdr", "joint_names"]
        status = _status(session)
        assert status.rejected == {"cdr": 2, "joint_names": 1} and status.frames == motion.n_frames
        for sub in subs:
            sub.undeclare()
    finally:
        node.stop()


def test_native_and_joint_state_performers_share_one_service(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, collector
) -> None:
    vocab = synthetic_vocab
    motion = perform(seed=6).motion.slice(0, 2400)
    node = ServiceNode(vocab, ServiceSettings(listen=[endpoint], ros2_joint_states=JOINT_STATE_KEY), "test").start()
    try:
        session = client()
        native, ros2 = collector(), collector()
        subs = [
            session.declare_subscriber(keys.actions(performer="ann"), native),
            session.declare_subscriber(keys.actions(performer="ros2"), ros2),
        ]
        time.sleep(0.3)
        pub = session.declare_publisher(keys.frames(performer="ann"), congestion_control=zenoh.CongestionControl.BLOCK)
        wait_for_match(pub)
        joints = session.declare_publisher(
            rmw_key("/joint_states", JOINT_STATE), congestion_control=zenoh.CongestionControl.BLOCK
        )
        wait_for_match(joints)
        names = [joint_name(c) for c in vocab.channels]
        lid = layout_id(vocab.channels)
        for i, row in enumerate(motion.values):  # interleaved, frame by frame
            pub.put(encode(Frame(performer="ann", seq=i, t=i / motion.fps, values=row.tolist(), layout=lid)))
            joints.put(encode_joint_state(names, radians_of(vocab.channels, row), i / motion.fps))
        assert node.wait_idle(60, received=2 * motion.n_frames)
        assert_matches_offline(native, vocab, motion.values)
        assert_matches_offline(ros2, vocab, motion.values)
        got = {type(e) for e in ros2.items}
        assert got == {ActionEvent}
        for entity in (*subs, pub, joints):
            entity.undeclare()
    finally:
        node.stop()


def test_serve_flag_alone_means_rmw_zenoh_joint_states() -> None:
    import argparse

    from primitives.cli.options import add_model_options, model_from_args

    parser = argparse.ArgumentParser()
    add_model_options(parser, ServiceSettings, "service")
    alone = model_from_args(parser.parse_args(["--ros2-joint-states"]), ServiceSettings, "service")
    assert alone.ros2_joint_states == JOINT_STATE_KEY
    given = model_from_args(parser.parse_args(["--ros2-joint-states", "joint_states"]), ServiceSettings, "service")
    assert given.ros2_joint_states == "joint_states"
    assert model_from_args(parser.parse_args([]), ServiceSettings, "service").ros2_joint_states is None


def test_stream_command_replays_an_mcap_as_rmw_zenoh_joint_states(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, collector, tmp_path, capsys
) -> None:
    from primitives.cli.main import main
    from primitives.data.io.ros2 import write_mcap

    vocab = synthetic_vocab
    motion = perform(seed=7).motion.slice(0, 1200)
    write_mcap(motion, tmp_path / "take.mcap", topic="/perf/joint_states")
    node = ServiceNode(vocab, ServiceSettings(listen=[endpoint], ros2_joint_states=JOINT_STATE_KEY), "test").start()
    try:
        actions = collector()
        sub = client().declare_subscriber(keys.actions(performer="ros2"), actions)
        time.sleep(0.3)
        argv = ["stream", str(tmp_path / "take.mcap"), "--topic", "/perf/joint_states", "--ros2", "--speed", "0",
                "--connect", endpoint]  # fmt: skip
        assert main(argv) == 0
        assert "JointState on 0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_" in capsys.readouterr().out
        assert node.wait_idle(60, received=motion.n_frames)
        assert node.ingest.frames == motion.n_frames and node.ingest.rejected == {}
        # The recording's frames, numbered from 1 as rmw_zenoh numbers them: the offline labels.
        expected = offline_labels(vocab, motion.values)
        n_changes = int(np.sum(expected[1:] != expected[:-1])) + 1
        assert actions.wait(lambda items: sum(1 for a in items if a.phase == "start") >= n_changes, 30)
        events = [e.model_copy(update={"seq": e.seq - 1}) for e in actions.items if isinstance(e, ActionEvent)]
        assert np.array_equal(frame_labels_from_events(events, motion.n_frames), expected)
        sub.undeclare()
    finally:
        node.stop()
