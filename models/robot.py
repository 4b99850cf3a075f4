"""``primitives robot``: Adonis follows imitation commands with PD servos, in real time.

The command callback only stores the newest command; the control loop steps the physics at
1 kHz, paced to the wall clock (or as fast as possible with ``--fast``), follows the command's
targets by their time from its arrival, holds the last target when a command ends or none
comes, holds where it is when no new command came for ``--hold-after`` seconds (the service
re-sends commands every 0.1 s while an action goes on, so silence means the service or the
performer is gone), and publishes its state (posture, tracking error) at ``--state-rate``. It never waits
for the network. With ``--ros2`` it also publishes its joint states and the recognized actions
as ROS 2 messages on rmw_zenoh's keys (:mod:`models.ros2`).
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.adonis import JOINTS
from models.mapping import ChannelMap
from models.monitor import ImitationMonitor
from models.ros2 import Ros2Out
from models.sim import AdonisSim
from primitives.errors import PrimitivesError
from service import keys
from service.codec import CodecError, encode, parse
from service.schemas import Frame, ImitationCommand, RobotState
from service.zconfig import add_zenoh_arguments, config_from_args, open_session, zenoh_settings

__all__ = ["CommandFollower", "robot_command", "run_robot"]

log = logging.getLogger("primitives.robot")


@dataclass
class _Active:
    targets: np.ndarray  # (n, 20) degrees
    velocity: np.ndarray
    dt: float
    started: float
    label: str


class CommandFollower:
    """Turns imitation commands into servo targets over simulated time, never faster than allowed.

    Each joint's target moves at most at its speed limit, the smaller of the joint's own
    (:attr:`models.adonis.JointSpec.speed`) and the command's ``max_speed`` (the training
    motion's largest), and speeds up or slows down at most at :attr:`ACCELERATION_SHARE` of the
    joint's acceleration limit; targets keep :attr:`LIMIT_MARGIN` inside the joints' ranges.
    Blends into a new command, jumps between commands and returns to a held posture all go
    through the same limits.

    Parameters
    ----------
    sim : AdonisSim
    hold_after : float, optional
        Seconds (simulated) after a command's arrival at which the robot stops following it and
        holds where it is, if no newer command came; None: follow every command to its end.
    """

    #: Seconds in which the target closes a small gap to the command's (the pull's gain is 1 / this).
    TIME_CONSTANT = 0.02
    #: Degrees inside each joint's range that targets keep to. A servo holding a target at the
    #: range's end sags past it (0.1-0.2 degrees) and engages MuJoCo's joint-limit constraint,
    #: whose release as the joint leaves jolts the links coupled to it (up to 2.2x a shoulder's
    #: acceleration limit in a single step).
    LIMIT_MARGIN = 1.0
    #: Share of each joint's acceleration limit that the target's speed changes at. The servos
    #: follow a target's acceleration with a little overshoot: planned at the full limit, the
    #: executed joints reached 1.05-1.12x it.
    ACCELERATION_SHARE = 0.9

    def __init__(self, sim: AdonisSim, hold_after: float | None = None) -> None:
        if hold_after is not None and not hold_after > 0:
            raise ValueError(f"hold_after must be > 0 seconds or None, got {hold_after}")
        self.sim = sim
        self.hold_after = hold_after
        #: Commands abandoned because no newer one came within ``hold_after``.
        self.abandoned = 0
        self.low = np.array([j.low for j in JOINTS]) + self.LIMIT_MARGIN
        self.high = np.array([j.high for j in JOINTS]) - self.LIMIT_MARGIN
        self.hold = np.clip(sim.positions, self.low, self.high)
        self.active: _Active | None = None
        self._maps: dict[tuple[str, ...], ChannelMap] = {}
        self.commands = 0
        self.joint_speed = np.array([j.speed for j in JOINTS])
        self.speed = self.joint_speed.copy()
        self.acceleration = np.array([j.acceleration for j in JOINTS])
        self.planned_acceleration = self.ACCELERATION_SHARE * self.acceleration
        self._target = self.hold.copy()
        self._velocity = np.zeros_like(self.hold)
        self._acceleration = np.zeros_like(self.hold)
        self._time = sim.time
        self.limited_steps = 0
        #: Largest executed speed of each joint over the speed limit in effect (see :meth:`observe`).
        self.peak_speed_ratio = np.zeros(len(JOINTS))
        #: Likewise for accelerations, against the joints' acceleration limits.
        self.peak_acceleration_ratio = np.zeros(len(JOINTS))
        self._observed: np.ndarray | None = None
        self._observed_at = sim.time

    def place(self, positions: np.ndarray) -> None:
        """Hold ``positions`` (degrees, kept :attr:`LIMIT_MARGIN` inside the ranges) from rest.

        E.g. after :meth:`AdonisSim.set_positions`.
        """
        self.hold = np.clip(np.array(positions, dtype=np.float64), self.low, self.high)
        self._target = self.hold.copy()
        self._velocity = np.zeros_like(self.hold)
        self._acceleration = np.zeros_like(self.hold)
        self.active = None

    def accept(
        self, channels: list[str], targets: np.ndarray, dt: float, label: str, max_speed: list[float] | None = None
    ) -> None:
        """A new command, starting now (simulated time)."""
        key = tuple(channels)
        if key not in self._maps:
            self._maps[key] = ChannelMap(channels)
        mapping = self._maps[key]
        rows = mapping(np.asarray(targets, dtype=np.float64))
        # Start from where the robot is: blend the first 0.1 s from the current target.
        n_blend = min(len(rows), max(1, round(0.1 / dt)))
        w = np.linspace(0.0, 1.0, n_blend)[:, None]
        rows[:n_blend] = (1 - w) * self._target[None, :] + w * rows[:n_blend]
        velocity = np.gradient(rows, axis=0) / dt if len(rows) > 1 else np.zeros_like(rows)
        self.active = _Active(rows, velocity, dt, self.sim.time, label)
        self.speed = self.joint_speed.copy()
        if max_speed is not None:
            self.speed = np.minimum(self.speed, mapping.speeds(max_speed))
        self.commands += 1

    def _desired(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.active
        if a is None:
            return self.hold, np.zeros_like(self.hold)
        if self.hold_after is not None and self.sim.time - a.started > self.hold_after:
            # Silence: hold where the target is now (braking within the limits), not where the
            # command was going.
            self.hold = self._target.copy()
            self.active = None
            self.abandoned += 1
            return self.hold, np.zeros_like(self.hold)
        k = (self.sim.time - a.started) / a.dt
        if k >= len(a.targets) - 1:
            self.hold = a.targets[-1].copy()
            self.active = None
            return self.hold, np.zeros_like(self.hold)
        i = int(k)
        frac = k - i
        return a.targets[i] * (1 - frac) + a.targets[i + 1] * frac, a.velocity[i]

    def advance(self) -> tuple[np.ndarray, np.ndarray]:
        """The servo target and target velocity (degrees, degrees/s) at the current simulated time.

        The target chases the command's with the command's velocity plus a pull towards it that
        brakes in time (at most ``sqrt(2 a |error|)``), the velocity bounded by the speed limits
        and changing at most by the acceleration limits: no step in position or velocity, so no
        kick from the servos' velocity feed-forward either. Near the end of a joint's range it
        brakes so as to stop at the limit.
        """
        desired, velocity = self._desired()
        step = self.sim.time - self._time
        self._time = self.sim.time
        if step <= 0:
            return self._target.copy(), self._velocity.copy()
        error = desired - self._target
        size = np.abs(error)
        pull = np.sign(error) * np.minimum(size / self.TIME_CONSTANT, np.sqrt(2.0 * self.planned_acceleration * size))
        want = np.clip(velocity + pull, -self.speed, self.speed)
        # Brake in time for the joint's range: a target never runs into a limit at speed.
        want = np.clip(want, -self._braking(self._target - self.low, step),
                       self._braking(self.high - self._target, step))  # fmt: skip
        change = self.planned_acceleration * step
        limited = np.abs(want - self._velocity) > change
        velocity = self._velocity + np.clip(want - self._velocity, -change, change)
        target = np.clip(self._target + velocity * step, self.low, self.high)
        velocity = (target - self._target) / step
        self._acceleration = (velocity - self._velocity) / step
        self._velocity, self._target = velocity, target
        self.limited_steps += int(limited.any())
        return self._target.copy(), self._velocity.copy()

    def _braking(self, room: np.ndarray, step: float) -> np.ndarray:
        """The fastest speed from which steps of ``step`` s stop within ``room`` at 80% of the acceleration limits."""
        a = 0.8 * self.acceleration * step
        return a * (np.sqrt(0.25 + 2.0 * np.maximum(room, 0.0) / (a * step)) - 0.5)

    def step(self) -> np.ndarray:
        """One physics step following the commands: :meth:`advance`, the servos, :meth:`observe`.

        Returns the servo target of the step (degrees).
        """
        target, velocity = self.advance()
        self.sim.step(target, target_velocity=velocity, target_acceleration=self._acceleration)
        self.observe()
        return target

    def observe(self) -> None:
        """After a physics step: record the executed speeds and accelerations against the limits in effect.

        Accelerations are the change of the joints' velocities over the step.
        """
        velocities = self.sim.velocities
        np.maximum(self.peak_speed_ratio, np.abs(velocities) / self.speed, out=self.peak_speed_ratio)
        step = self.sim.time - self._observed_at
        if self._observed is not None and step > 0:
            ratio = np.abs(velocities - self._observed) / step / self.acceleration
            np.maximum(self.peak_acceleration_ratio, ratio, out=self.peak_acceleration_ratio)
        self._observed, self._observed_at = velocities, self.sim.time


class _Inbox:
    """The command subscription's callback: the newest command (of ``performer`` only, when
    given), with the undecodable and the other performers' commands counted."""

    def __init__(self, performer: str | None) -> None:
        self.performer = performer
        self.bad = 0
        self.others = 0
        self._newest: ImitationCommand | None = None
        self._lock = threading.Lock()

    def __call__(self, sample: Any) -> None:
        try:
            message: Any = parse(sample.payload.to_bytes(), ImitationCommand)
        except CodecError:
            self.bad += 1
            return
        if self.performer is not None and message.performer != self.performer:
            self.others += 1
            return
        with self._lock:
            self._newest = message  # only the newest matters

    def take(self) -> ImitationCommand | None:
        """The newest command not taken yet, or None."""
        with self._lock:
            command, self._newest = self._newest, None
        return command


def _watch_performer(session: Any, prefix: str, performer: str, stop: threading.Event) -> tuple[ImitationMonitor, Any]:
    """The imitation monitor fed with ``performer``'s frames (its subscriber returned), scored
    once a second off the control loop (a window's figure takes milliseconds)."""
    monitor = ImitationMonitor()

    def on_frame(sample: Any) -> None:
        try:
            frame: Any = parse(sample.payload.to_bytes(), Frame)
        except CodecError:
            return  # the service counts bad frames; the monitor only skips them
        monitor.add_frame(time.perf_counter(), frame.values, frame.layout, frame.channels)

    def score() -> None:
        while not stop.wait(1.0):
            monitor.update()

    subscriber = session.declare_subscriber(keys.frames(prefix, performer), on_frame)
    threading.Thread(target=score, name="imitation-monitor", daemon=True).start()
    return monitor, subscriber


def _state(robot: str, sim: AdonisSim, follower: CommandFollower, tracking: float, monitor: Any) -> RobotState:
    """The state message of now: posture, tracking error, and the imitation when monitored."""
    fit = None
    if monitor is not None:
        monitor.add_robot(time.perf_counter(), sim.positions)
        fit = monitor.latest
    return RobotState(
        robot=robot, t=sim.time, positions=sim.positions.round(3).tolist(), tracking_error_deg=tracking,
        command_label=follower.active.label if follower.active else None,
        imitation_rms_deg=round(fit.rms_deg, 3) if fit else None, imitation_lag_s=fit.lag_s if fit else None,
        imitation_within_10deg=round(fit.within_share, 3) if fit else None,
        imitation_seconds=monitor.seconds if fit and monitor else None,
    )  # fmt: skip


def _follow(follower: CommandFollower, command: ImitationCommand | None) -> None:
    if command is None:
        return
    try:
        follower.accept(command.channels, command.array(), command.dt, command.label, command.max_speed)
    except ValueError as error:
        log.warning("command ignored: %s", error)


def run_robot(
    session: Any,
    robot: str = "adonis",
    prefix: str = "primitives",
    fast: bool = False,
    seconds: float = 0.0,
    state_rate: float = 50.0,
    stop: threading.Event | None = None,
    frames: list[np.ndarray] | None = None,
    frame_every: float = 0.0,
    performer: str | None = None,
    hold_after: float | None = 1.0,
    ros2_domain: int | None = None,
    ros2_style: str = "rmw_zenoh",
) -> dict[str, float]:
    """The control loop; returns counters. ``frames`` collects rendered images every ``frame_every`` s.

    With ``performer``, the robot follows that performer's commands only (a service imitating
    several performers sends all their commands on this robot's key; the others are counted as
    ``commands_of_others``), and it also subscribes to that performer's frames and reports its
    imitation against them (:class:`models.monitor.ImitationMonitor`) in every state message.
    ``hold_after``: see :class:`CommandFollower`. With ``ros2_domain``, the joint states and
    the recognized actions are also published as ROS 2 messages in that domain
    (:class:`models.ros2.Ros2Out`, keys of ``ros2_style``), the joint states at ``state_rate``.
    """
    sim = AdonisSim()
    follower = CommandFollower(sim, hold_after)
    stop = stop or threading.Event()
    inbox = _Inbox(performer)
    declared = [session.declare_subscriber(keys.commands(prefix, robot), inbox)]
    pub = session.declare_publisher(keys.robot_state(prefix, robot))
    ros2 = Ros2Out(session, robot, prefix, ros2_domain, ros2_style) if ros2_domain is not None else None
    monitor = None
    if performer is not None:
        monitor, watcher = _watch_performer(session, prefix, performer, stop)
        declared.append(watcher)
    errors: list[float] = []
    steps_per_state = max(1, round(1.0 / (state_rate * sim.model.opt.timestep)))
    wall0 = time.perf_counter()
    step, next_frame = 0, 0.0
    try:
        while not stop.is_set() and (seconds <= 0 or sim.time < seconds):
            _follow(follower, inbox.take())
            target = follower.step()
            step += 1
            errors.append(float(np.sqrt(np.mean((sim.positions - target) ** 2))))
            if step % steps_per_state == 0:
                pub.put(encode(_state(robot, sim, follower, errors[-1], monitor)))
                if ros2 is not None:
                    ros2.joint_state(sim.positions)
            if frames is not None and frame_every > 0 and sim.time >= next_frame:
                frames.append(sim.render())
                next_frame += frame_every
            ahead = sim.time - (time.perf_counter() - wall0)
            if not fast and ahead > 0.002:
                time.sleep(ahead)
    finally:
        stop.set()
        for declaration in [*declared, pub]:
            declaration.undeclare()
        if ros2 is not None:
            ros2.close()
        sim.close()
    wall = time.perf_counter() - wall0
    return {
        "sim_seconds": sim.time,
        "wall_seconds": wall,
        "realtime_factor": sim.time / wall if wall > 0 else 0.0,
        "commands": follower.commands,
        "commands_abandoned": follower.abandoned,
        "bad_commands": inbox.bad,
        "commands_of_others": inbox.others,
        "tracking_rms_deg": float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0,
        "peak_speed_ratio": float(follower.peak_speed_ratio.max()),
        "peak_acceleration_ratio": float(follower.peak_acceleration_ratio.max()),
        **_imitation_result(monitor),
        **({f"ros2_{k}": v for k, v in ros2.published.items()} if ros2 is not None else {}),
    }


def _imitation_result(monitor: Any) -> dict[str, float]:
    fit = monitor.update() if monitor is not None else None
    if fit is None:
        return {}
    return {"imitation_rms_deg": fit.rms_deg, "imitation_lag_s": fit.lag_s, "imitation_within_10deg": fit.within_share}


def robot_command(parser: argparse.ArgumentParser) -> Any:
    """Simulate Adonis in MuJoCo and follow imitation commands with PD servos."""
    parser.add_argument("--robot", default="adonis", help="robot id (default %(default)s)")
    parser.add_argument("--fast", action="store_true", help="step as fast as possible, not in real time")
    parser.add_argument("--seconds", type=float, default=0.0, help="stop after this much simulated time")
    parser.add_argument("--state-rate", type=float, default=50.0, help="state messages per second")
    parser.add_argument(
        "--performer",
        default=None,
        help="follow this performer's commands only, watch its frames and report the imitation against them",
    )
    parser.add_argument(
        "--hold-after",
        type=float,
        default=1.0,
        help="hold posture when no new command came for this many seconds (0: follow every command to its end)",
    )
    parser.add_argument(
        "--ros2",
        nargs="?",
        const="rmw_zenoh",
        choices=["rmw_zenoh", "bridge"],
        help="also publish /<robot>/joint_states (sensor_msgs/JointState) and /<robot>/recognized_actions "
        "(std_msgs/String, JSON) on rmw_zenoh's keys (the flag alone) or as zenoh-bridge-ros2dds maps topics",
    )
    parser.add_argument("--ros2-domain", type=int, default=0, help="ROS domain id for --ros2 (default %(default)s)")
    add_zenoh_arguments(parser)

    def run(args: argparse.Namespace) -> int:
        if not 0 <= args.ros2_domain <= 232:
            raise PrimitivesError(f"--ros2-domain must be 0..232, got {args.ros2_domain}")
        if args.hold_after < 0:
            raise PrimitivesError(f"--hold-after must be >= 0 seconds, got {args.hold_after}")
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        config = config_from_args(args)
        with open_session(config) as session:
            result = run_robot(session, args.robot, zenoh_settings(args).prefix, args.fast, args.seconds,
                               args.state_rate, stop, performer=args.performer,
                               hold_after=args.hold_after or None,
                               ros2_domain=args.ros2_domain if args.ros2 else None,
                               ros2_style=args.ros2 or "rmw_zenoh")  # fmt: skip
        print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in result.items()), flush=True)
        return 0

    return run
