"""``primitives stream``: replay recorded motion as live frames, at the recorded rate or faster.

Frames go out as the service's native messages, or with ``--ros2`` as CDR
``sensor_msgs/msg/JointState`` on an rmw_zenoh key, as a ROS 2 node publishing ``/joint_states``
under rmw_zenoh would send them (with rmw_zenoh's attachment).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import zenoh

from primitives.data.io import read_motion
from primitives.data.io.ros2 import JOINT_STATE, encode_joint_state, joint_name, joint_positions
from primitives.errors import PrimitivesError
from service import keys
from service.codec import encode
from service.ros2 import JOINT_STATE_KEY, Attachment, rmw_key
from service.schemas import Frame, layout_id
from service.zconfig import add_zenoh_arguments, config_from_args, open_session, zenoh_settings

__all__ = ["stream_command", "stream_joint_states", "stream_motion", "wait_matched"]


def stream_motion(
    session: Any,
    performer: str,
    values: np.ndarray,
    channels: list[str],
    fps: float,
    prefix: str = "primitives",
    speed: float = 1.0,
    drop: float = 0.0,
    jitter_ms: float = 0.0,
    seed: int = 0,
    start_seq: int = 0,
) -> dict[str, int]:
    """Publish frames in real time (``speed`` x; 0 = as fast as possible), with optional losses and jitter.

    The first frame and every 120th carry the channel names; the others only the layout id.

    Returns ``sent``, ``dropped`` (left out by ``drop``) and ``unmatched``: frames sent while no
    subscriber (no service) was matched, which reached nobody. Whether the others were processed
    only the service's status can tell.
    """
    rng = np.random.default_rng(seed)
    lid = layout_id(channels)
    pub = session.declare_publisher(
        keys.frames(prefix, performer),
        congestion_control=zenoh.CongestionControl.BLOCK,
        priority=zenoh.Priority.DATA_HIGH,
    )
    sent = dropped = unmatched = 0
    t_start = time.perf_counter()
    try:
        for i, row in enumerate(values):
            if speed > 0:
                due = t_start + i / (fps * speed) + (rng.uniform(0, jitter_ms) / 1000.0 if jitter_ms else 0.0)
                pause = due - time.perf_counter()
                if pause > 0:
                    time.sleep(pause)
            if drop and rng.random() < drop:
                dropped += 1
                continue
            named = i % 120 == 0
            frame = Frame(
                performer=performer,
                seq=start_seq + i,
                t=i / fps,
                values=row.tolist(),
                layout=lid,
                channels=list(channels) if named else None,
            )
            pub.put(encode(frame))
            sent += 1
            if not pub.matching_status.matching:
                unmatched += 1
    finally:
        pub.undeclare()
    return {"sent": sent, "dropped": dropped, "unmatched": unmatched}


def stream_joint_states(
    session: Any,
    key: str,
    values: np.ndarray,
    channels: list[str],
    fps: float,
    speed: float = 1.0,
    start: float | None = None,
    start_seq: int = 1,
) -> dict[str, int]:
    """Publish frames as CDR JointState messages on ``key`` (names ``<bone>_<dof>``, radians).

    Header stamps run from ``start`` (default: now) at ``fps``; each message carries rmw_zenoh's
    attachment (sequence number from ``start_seq``, source time, a gid). Returns ``sent`` and
    ``unmatched`` as :func:`stream_motion` does.
    """
    names = [joint_name(c) for c in channels]
    stamp0 = time.time() if start is None else start
    gid = Attachment.new_gid()
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    sent = unmatched = 0
    t_start = time.perf_counter()
    try:
        for i, row in enumerate(values):
            if speed > 0:
                pause = t_start + i / (fps * speed) - time.perf_counter()
                if pause > 0:
                    time.sleep(pause)
            positions = joint_positions(channels, row)
            stamp = stamp0 + i / fps
            attachment = Attachment(start_seq + i, time.time_ns(), gid).encode()
            pub.put(encode_joint_state(names, positions, stamp), attachment=attachment)
            sent += 1
            if not pub.matching_status.matching:
                unmatched += 1
    finally:
        pub.undeclare()
    return {"sent": sent, "dropped": 0, "unmatched": unmatched}


def stream_command(parser: argparse.ArgumentParser) -> Any:
    """Stream a recorded motion (ASF/AMC, BVH, CSV, MCAP, rosbag2) as live frames of one performer."""
    parser.add_argument("file", help="motion file or rosbag2 folder")
    parser.add_argument("--topic", help="JointState topic of a ROS 2 recording (default: its only one)")
    parser.add_argument(
        "--ros2",
        nargs="?",
        const="0/joint_states",
        metavar="DOMAIN/TOPIC",
        help="send CDR sensor_msgs/JointState as rmw_zenoh would, on <domain>/<topic>/<type>/<hash> "
        f"(the flag alone: 0/joint_states; serve takes them with --ros2-joint-states, default {JOINT_STATE_KEY})",
    )
    parser.add_argument("--performer", "-p", default="performer-1", help="performer id (default %(default)s)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed; 0: as fast as possible")
    parser.add_argument("--drop", type=float, default=0.0, help="fraction of frames to drop at random")
    parser.add_argument("--jitter-ms", type=float, default=0.0, help="random send delay up to this many ms")
    parser.add_argument("--loop", type=int, default=1, help="play this many times")
    parser.add_argument("--wait", type=float, default=5.0, help="seconds to wait for a subscriber")
    add_zenoh_arguments(parser)

    def run(args: argparse.Namespace) -> int:
        motion = read_motion(args.file, args.topic)
        ros2_key = _ros2_key(args.ros2) if args.ros2 else None
        with open_session(config_from_args(args)) as session:
            total = _stream_file(session, motion, args, ros2_key)
        who = f"JointState on {ros2_key}" if ros2_key else args.performer
        print(
            f"streamed {args.file} as {who}: {total['sent']} frames sent "
            f"({total['unmatched']} while no service was subscribed), {total['dropped']} left out by --drop; "
            "the service's status tells what it processed"
        )
        return 0

    return run


def wait_matched(publisher: Any, seconds: float = 10.0) -> bool:
    """Wait until ``publisher`` has a matching subscriber (the service's), at most ``seconds``;
    whether it has one.

    Frames put before the match reach no one and are counted nowhere; a fixed pause is too
    short on a loaded machine.
    """
    deadline = time.monotonic() + seconds
    while not publisher.matching_status.matching:
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.02)
    return True


def _stream_file(session: Any, motion: Any, args: argparse.Namespace, ros2_key: str | None) -> dict[str, int]:
    """``args.loop`` plays of ``motion``, natively or as JointState on ``ros2_key``, once a
    subscriber matched (``args.wait`` seconds at most); the counts summed over the plays."""
    prefix = zenoh_settings(args).prefix
    probe = session.declare_publisher(ros2_key or keys.frames(prefix, args.performer))
    wait_matched(probe, args.wait)
    probe.undeclare()
    total = {"sent": 0, "dropped": 0, "unmatched": 0}
    channels = list(motion.channels)
    for k in range(args.loop):
        if ros2_key is not None:
            first = 1 + k * motion.n_frames
            r = stream_joint_states(session, ros2_key, motion.values, channels, motion.fps, args.speed, start_seq=first)
        else:
            r = stream_motion(
                session, args.performer, motion.values, channels, motion.fps, prefix, args.speed, args.drop,
                args.jitter_ms, seed=k, start_seq=k * motion.n_frames,
            )  # fmt: skip
        total = {key: total[key] + r[key] for key in total}
    return total


def _ros2_key(given: str) -> str:
    """The rmw_zenoh key of ``<domain>/<topic>`` (``0/joint_states``) for JointState."""
    domain, _, topic = given.partition("/")
    try:
        return rmw_key(topic, JOINT_STATE, int(domain))
    except ValueError as error:
        raise PrimitivesError(f"--ros2 {given!r}: give <domain>/<topic>, e.g. 0/joint_states ({error})") from None
