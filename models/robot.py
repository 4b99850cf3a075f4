"""``primitives robot``: Adonis follows imitation commands with PD servos, in real time.

The command callback only stores the newest command; the control loop steps the physics at
1 kHz, paced to the wall clock (or as fast as possible with ``--fast``), follows the command's
targets by their time from its arrival, holds the last target when a command ends or none
comes, and publishes its state (posture, tracking error) at ``--state-rate``. It never waits
for the network.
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

from models.mapping import ChannelMap
from models.sim import AdonisSim
from service.zconfig import add_zenoh_arguments, config_from_args, zenoh_settings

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
    """Turns imitation commands into servo targets over simulated time."""

    def __init__(self, sim: AdonisSim) -> None:
        self.sim = sim
        self.hold = sim.positions.copy()
        self.active: _Active | None = None
        self._maps: dict[tuple[str, ...], ChannelMap] = {}
        self.commands = 0

    def accept(self, channels: list[str], targets: np.ndarray, dt: float, label: str) -> None:
        """A new command, starting now (simulated time)."""
        key = tuple(channels)
        if key not in self._maps:
            self._maps[key] = ChannelMap(channels)
        rows = self._maps[key](np.asarray(targets, dtype=np.float64))
        # Start from where the robot is: blend the first 0.1 s from the held posture.
        n_blend = min(len(rows), max(1, round(0.1 / dt)))
        w = np.linspace(0.0, 1.0, n_blend)[:, None]
        rows[:n_blend] = (1 - w) * self.target_now()[None, :] + w * rows[:n_blend]
        velocity = np.gradient(rows, axis=0) / dt if len(rows) > 1 else np.zeros_like(rows)
        self.active = _Active(rows, velocity, dt, self.sim.time, label)
        self.commands += 1

    def target_now(self) -> np.ndarray:
        """The servo target at the current simulated time."""
        a = self.active
        if a is None:
            return self.hold
        k = (self.sim.time - a.started) / a.dt
        if k >= len(a.targets) - 1:
            self.hold = a.targets[-1].copy()
            self.active = None
            return self.hold
        i = int(k)
        frac = k - i
        return a.targets[i] * (1 - frac) + a.targets[i + 1] * frac

    def velocity_now(self) -> np.ndarray | None:
        a = self.active
        if a is None:
            return None
        i = min(int((self.sim.time - a.started) / a.dt), len(a.velocity) - 1)
        return a.velocity[i]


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
) -> dict[str, float]:
    """The control loop; returns counters. ``frames`` collects rendered images every ``frame_every`` s."""
    from service import keys
    from service.codec import CodecError, encode, parse
    from service.schemas import ImitationCommand, RobotState

    sim = AdonisSim()
    follower = CommandFollower(sim)
    inbox: list[ImitationCommand] = []
    lock = threading.Lock()
    stop = stop or threading.Event()
    bad = 0

    def on_command(sample: Any) -> None:
        nonlocal bad
        try:
            message: Any = parse(sample.payload.to_bytes(), ImitationCommand)
        except CodecError:
            bad += 1
            return
        with lock:
            inbox[:] = [message]  # only the newest matters

    sub = session.declare_subscriber(keys.commands(prefix, robot), on_command)
    pub = session.declare_publisher(keys.robot_state(prefix, robot))
    errors: list[float] = []
    steps_per_state = max(1, round(1.0 / (state_rate * sim.model.opt.timestep)))
    wall0 = time.perf_counter()
    step = 0
    next_frame = 0.0
    try:
        while not stop.is_set() and (seconds <= 0 or sim.time < seconds):
            with lock:
                command = inbox.pop() if inbox else None
            if command is not None:
                try:
                    follower.accept(command.channels, command.array(), command.dt, command.label)
                except ValueError as error:
                    log.warning("command ignored: %s", error)
            target = follower.target_now()
            sim.step(target, target_velocity=follower.velocity_now())
            step += 1
            tracking = float(np.sqrt(np.mean((sim.positions - target) ** 2)))
            errors.append(tracking)
            if step % steps_per_state == 0:
                label = follower.active.label if follower.active else None
                state = RobotState(robot=robot, t=sim.time, positions=sim.positions.round(3).tolist(),
                                   tracking_error_deg=tracking, command_label=label)  # fmt: skip
                pub.put(encode(state))
            if frames is not None and frame_every > 0 and sim.time >= next_frame:
                frames.append(sim.render())
                next_frame += frame_every
            if not fast:
                ahead = sim.time - (time.perf_counter() - wall0)
                if ahead > 0.002:
                    time.sleep(ahead)
    finally:
        sub.undeclare()
        pub.undeclare()
        sim.close()
    wall = time.perf_counter() - wall0
    return {
        "sim_seconds": sim.time,
        "wall_seconds": wall,
        "realtime_factor": sim.time / wall if wall > 0 else 0.0,
        "commands": follower.commands,
        "bad_commands": bad,
        "tracking_rms_deg": float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0,
    }


def robot_command(parser: argparse.ArgumentParser) -> Any:
    """Simulate Adonis in MuJoCo and follow imitation commands with PD servos."""
    parser.add_argument("--robot", default="adonis", help="robot id (default %(default)s)")
    parser.add_argument("--fast", action="store_true", help="step as fast as possible, not in real time")
    parser.add_argument("--seconds", type=float, default=0.0, help="stop after this much simulated time")
    parser.add_argument("--state-rate", type=float, default=50.0, help="state messages per second")
    add_zenoh_arguments(parser)

    def run(args: argparse.Namespace) -> int:
        import zenoh

        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        config = config_from_args(args)
        with zenoh.open(config) as session:
            result = run_robot(session, args.robot, zenoh_settings(args).prefix, args.fast, args.seconds,
                               args.state_rate, stop)  # fmt: skip
        print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in result.items()), flush=True)
        return 0

    return run
