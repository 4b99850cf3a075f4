"""Adonis as a ROS 2 node would appear under rmw_zenoh: its joint states and the recognized actions.

:class:`Ros2Out` publishes, on rmw_zenoh's keys of domain ``domain`` (see :mod:`service.ros2`):

| topic | type | what |
| --- | --- | --- |
| ``/<robot>/joint_states`` | ``sensor_msgs/msg/JointState`` | Adonis' 20 joints, radians, wall-clock stamps |
| ``/<robot>/recognized_actions`` | ``std_msgs/msg/String`` | each action event of the service, as JSON |

Joint names are Adonis' channels with ``_`` for the space (``lshoulder_rx``).

Each message carries rmw_zenoh's attachment (sequence number, source time, the publisher's gid).
With ``style="bridge"`` the keys are the topic names alone (``adonis/joint_states``), as
``zenoh-bridge-ros2dds`` maps them to DDS.
The action events come from the service's action keys (``<prefix>/performers/*/actions``); the
JSON has the event's fields (``performer``, ``phase``, ``label``, ``unit``, ``confidence``,
``start``, ``end``, ``seq``, ``params``).
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import zenoh

from models.adonis import JOINTS
from primitives.data.io.ros2 import JOINT_STATE, encode_joint_state
from service import keys
from service.codec import CodecError, parse
from service.ros2 import STRING, Attachment, encode_string, rmw_key
from service.schemas import ActionEvent

__all__ = ["Ros2Out"]


class Ros2Out:
    """Publishers of Adonis' ROS 2 topics on an open Zenoh session.

    Parameters
    ----------
    session : zenoh.Session
    robot : str
        The robot id, which is also the topics' namespace.
    prefix : str
        The service's key prefix (for the action events).
    domain : int
        The ROS domain id (``ROS_DOMAIN_ID``; rmw_zenoh's keys only).
    style : {"rmw_zenoh", "bridge"}
        rmw_zenoh's keys, or the topic names of ``zenoh-bridge-ros2dds``.
    """

    def __init__(
        self, session: Any, robot: str = "adonis", prefix: str = "primitives", domain: int = 0, style: str = "rmw_zenoh"
    ) -> None:
        if style not in ("rmw_zenoh", "bridge"):
            raise ValueError(f"style must be 'rmw_zenoh' or 'bridge', got {style!r}")
        if style == "rmw_zenoh":
            self.joint_key = rmw_key(f"/{robot}/joint_states", JOINT_STATE, domain)
            self.action_key = rmw_key(f"/{robot}/recognized_actions", STRING, domain)
        else:
            self.joint_key, self.action_key = f"{robot}/joint_states", f"{robot}/recognized_actions"
        self.names = [j.name for j in JOINTS]
        self._gids = {"joints": Attachment.new_gid(), "actions": Attachment.new_gid()}
        self._sequence = {"joints": 0, "actions": 0}
        self._lock = threading.Lock()
        block = zenoh.CongestionControl.BLOCK
        self._joints = session.declare_publisher(self.joint_key, congestion_control=zenoh.CongestionControl.DROP)
        self._actions = session.declare_publisher(self.action_key, congestion_control=block)
        self._events = session.declare_subscriber(keys.actions(prefix), self._on_action)
        self.published = {"joints": 0, "actions": 0}

    def _attachment(self, which: str) -> bytes:
        with self._lock:
            self._sequence[which] += 1
            return Attachment(self._sequence[which], time.time_ns(), self._gids[which]).encode()

    def joint_state(self, positions_deg: np.ndarray, stamp: float | None = None) -> None:
        """Publish Adonis' posture (degrees, in :data:`~models.adonis.JOINTS` order) as a JointState."""
        payload = encode_joint_state(self.names, np.radians(positions_deg), time.time() if stamp is None else stamp)
        self._joints.put(payload, attachment=self._attachment("joints"))
        self.published["joints"] += 1

    def _on_action(self, sample: Any) -> None:
        try:
            event = parse(sample.payload.to_bytes(), ActionEvent)
        except CodecError:
            return  # not ours to count: the service validated what it published
        self._actions.put(encode_string(event.model_dump_json()), attachment=self._attachment("actions"))
        with self._lock:
            self.published["actions"] += 1

    def close(self) -> None:
        """Undeclare the publishers and the subscriber."""
        for entity in (self._events, self._joints, self._actions):
            entity.undeclare()
