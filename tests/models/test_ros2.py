"""Adonis on ROS 2 topics: its joint states and the recognized actions on rmw_zenoh's keys."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
import zenoh

from models.adonis import JOINTS
from models.robot import run_robot
from primitives.data.io.ros2 import decode_joint_state, typestore
from service import keys
from service.codec import encode, parse
from service.ros2 import STRING, Attachment, rmw_key
from service.schemas import ActionEvent, RobotState
from service.zconfig import zenoh_config
from tests.service.conftest import free_port, wait_for_match


@pytest.mark.parametrize("style", ["rmw_zenoh", "bridge"])
def test_robot_publishes_joint_states_and_recognized_actions_as_ros2_messages(style: str) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    joints: list[tuple[bytes, bytes | None]] = []
    actions: list[bytes] = []
    states: list[RobotState] = []
    stop = threading.Event()
    result: dict[str, float] = {}
    if style == "rmw_zenoh":
        joint_key = "3/adonis/joint_states/sensor_msgs::msg::dds_::JointState_/*"
        action_key = rmw_key("/adonis/recognized_actions", STRING, 3)
    else:
        joint_key, action_key = "adonis/joint_states", "adonis/recognized_actions"
    with (
        zenoh.open(zenoh_config("peer", listen=[endpoint])) as hub,
        zenoh.open(zenoh_config("peer", connect=[endpoint])) as robot_session,
    ):

        def on_joints(sample: zenoh.Sample) -> None:
            attachment = sample.attachment.to_bytes() if sample.attachment is not None else None
            joints.append((sample.payload.to_bytes(), attachment))

        subs = [
            # What a ROS 2 subscriber under rmw_zenoh listens on (any type hash), or the bridge.
            hub.declare_subscriber(joint_key, on_joints),
            hub.declare_subscriber(action_key, lambda s: actions.append(s.payload.to_bytes())),
            hub.declare_subscriber(keys.robot_state(robot="adonis"),
                                   lambda s: states.append(parse(s.payload.to_bytes()))),  # type: ignore[arg-type]
        ]  # fmt: skip
        robot = threading.Thread(
            target=lambda: result.update(run_robot(robot_session, stop=stop, ros2_domain=3, ros2_style=style)),
            daemon=True,
        )
        robot.start()
        events = hub.declare_publisher(keys.actions(performer="p1"))
        wait_for_match(events)
        event = ActionEvent(performer="p1", phase="start", label="wave", unit=2, confidence=0.9, start=1.5, seq=90)
        events.put(encode(event))
        time.sleep(1.0)
        stop.set()
        robot.join(timeout=10)
        for sub in subs:
            sub.undeclare()
    assert len(joints) >= 20 and len(actions) == 1
    samples = [decode_joint_state(payload) for payload, _ in joints]
    assert samples[-1].names == tuple(j.name for j in JOINTS) == tuple(j.channel.replace(" ", "_") for j in JOINTS)
    # Radians of the posture the robot state reports in degrees, stamped with the wall clock.
    last = samples[-1]
    assert abs(last.stamp - time.time()) < 30
    # Published in the same control step as a robot state (both at the state rate).
    assert any(np.allclose(np.degrees(last.positions), s.positions, atol=0.01) for s in states[-3:])
    sequence = [Attachment.decode(a).sequence for _, a in joints]  # type: ignore[union-attr]
    assert sequence == list(range(1, len(joints) + 1))
    text = typestore().deserialize_cdr(actions[0], STRING).data
    assert json.loads(text) == json.loads(event.model_dump_json())
    assert result["ros2_joints"] == len(joints) and result["ros2_actions"] == 1
