"""Adonis in MuJoCo: structure, tracking, speed, mapping; the robot process over Zenoh."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from models.adonis import JOINTS, adonis_xml
from models.mapping import ChannelMap
from models.sim import AdonisSim, tracking_rms
from primitives.data.io import read_motion
from primitives.data.synthetic import ADONIS_CHANNELS, perform
from primitives.segment.resampling import resample
from service import keys
from service.codec import encode, parse
from service.schemas import ImitationCommand, RobotState
from service.zconfig import zenoh_config
from tests.service.conftest import free_port


def test_eight_links_twenty_dof_seven_per_arm_gravity() -> None:
    import mujoco

    model = mujoco.MjModel.from_xml_string(adonis_xml())
    moving = {model.body(i).name for i in range(model.nbody)} - {"world", "pelvis"}
    assert moving == {"torso", "head", "lupperarm", "rupperarm", "lforearm", "rforearm", "lhand", "rhand"}
    assert model.nq == model.nv == model.nu == 20
    assert sum(j.channel.startswith(("lshoulder", "lelbow", "lwrist")) for j in JOINTS) == 7
    assert tuple(j.channel for j in JOINTS) == ADONIS_CHANNELS
    assert model.opt.gravity[2] == pytest.approx(-9.81)
    total = sum(model.body(i).mass[0] for i in range(model.nbody))
    assert 40 < total < 60  # the upper body of an adult


def test_tracks_the_synthetic_performance_within_three_degrees_per_joint() -> None:
    sim = AdonisSim()
    motion = perform(seed=3).motion
    targets = resample(motion.values, int(motion.duration / sim.model.opt.timestep))
    velocity = np.gradient(targets, axis=0) / sim.model.opt.timestep
    sim.set_positions(targets[0])
    actual = []
    for q, qd in zip(targets, velocity, strict=True):
        sim.step(q, target_velocity=qd)
        actual.append(sim.positions)
    rms = tracking_rms(np.array(actual), np.clip(targets, sim.low, sim.high))
    assert rms.max() < 3.0, dict(zip(sim.channels, rms.round(2), strict=True))
    # How much faster than real time the loop runs is measured by bench/imitation.py (realtime_factor).


def test_without_gravity_compensation_the_arms_sag() -> None:
    errors = []
    for compensate in (True, False):
        sim = AdonisSim(gravity_compensation=compensate)
        hold = np.zeros(20)
        hold[ADONIS_CHANNELS.index("lshoulder rz")] = 90.0  # arm held out to the side
        sim.set_positions(hold)
        sim.step(hold, n=1000)
        errors.append(abs(sim.positions[ADONIS_CHANNELS.index("lshoulder rz")] - 90.0))
    assert errors[0] < 0.1 < errors[1]


def test_channel_maps(cmu: Path) -> None:
    identity = ChannelMap(ADONIS_CHANNELS)
    row = np.linspace(-20, 20, 20)
    np.testing.assert_allclose(identity(row)[0], np.clip(row, identity.low, identity.high))
    motion = read_motion(cmu / "amc" / "13_29.amc")
    mapped = ChannelMap(motion.channels)(motion.values[::120])
    assert mapped.shape == (len(motion.values[::120]), 20)
    assert np.all(mapped >= mapped.min()) and np.all(np.isfinite(mapped))
    with pytest.raises(ValueError, match="no mapping"):
        ChannelMap(["x rx"])


def _spawn(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "primitives.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )


def _stop(p: subprocess.Popen[bytes]) -> str:
    p.send_signal(signal.SIGTERM)
    try:
        return p.communicate(timeout=20)[0].decode(errors="replace")
    except subprocess.TimeoutExpired:
        p.kill()
        return p.communicate()[0].decode(errors="replace")


def test_robot_process_follows_commands_survives_and_resumes(tmp_path: Path) -> None:
    router = f"tcp/127.0.0.1:{free_port()}"
    states: list[RobotState] = []

    def on_state(sample: zenoh.Sample) -> None:
        message = parse(sample.payload.to_bytes())
        assert isinstance(message, RobotState)
        states.append(message)

    target = np.zeros(20)
    target[ADONIS_CHANNELS.index("relbow rx")] = 90.0
    command = ImitationCommand.pack(
        target * np.arange(51)[:, None] / 50,
        robot="adonis", performer="p", label="bend", t0=0.0, dt=0.01, channels=list(ADONIS_CHANNELS),
    )  # fmt: skip
    processes = [_spawn("router", "--listen", router)]
    try:
        time.sleep(1.0)
        with zenoh.open(zenoh_config("peer", connect=[router])) as session:
            sub = session.declare_subscriber(keys.robot_state(robot="adonis"), on_state)
            pub = session.declare_publisher(keys.commands(robot="adonis"))
            for attempt in range(2):  # start, kill, start again: it resumes
                robot = _spawn("robot", "--connect", router)
                deadline = time.monotonic() + 30
                while not states and time.monotonic() < deadline:
                    time.sleep(0.05)
                assert states, "the robot published no state"
                pub.put(encode(command))
                deadline = time.monotonic() + 10
                elbow = ADONIS_CHANNELS.index("relbow rx")
                while time.monotonic() < deadline and abs(states[-1].positions[elbow] - 90.0) > 2.0:
                    time.sleep(0.05)
                assert abs(states[-1].positions[elbow] - 90.0) < 2.0, attempt
                time.sleep(0.3)  # holds the posture after the command ended
                assert abs(states[-1].positions[elbow] - 90.0) < 2.0
                assert states[-1].command_label is None
                pub.put(b"not a command")  # bad input is ignored, the loop keeps running
                robot.kill()  # killed, not stopped
                robot.communicate(timeout=10)  # reaps it and closes its pipe
                states.clear()
            sub.undeclare()
            pub.undeclare()
    finally:
        for p in reversed(processes):
            _stop(p)


def test_the_robot_reports_its_imitation_of_the_performer_it_watches() -> None:
    import threading

    from clients.stream import stream_motion
    from models.robot import run_robot

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    motion = perform(seed=2).motion.slice(0, 240)  # 4 s
    states: list[RobotState] = []
    stop = threading.Event()
    result: dict[str, float] = {}
    with (
        zenoh.open(zenoh_config("peer", listen=[endpoint])) as hub,
        zenoh.open(zenoh_config("peer", connect=[endpoint])) as robot_session,
    ):
        sub = hub.declare_subscriber(
            keys.robot_state(robot="adonis"),
            lambda s: states.append(parse(s.payload.to_bytes())),  # type: ignore[arg-type]
        )
        robot = threading.Thread(
            # One command for the whole performance, not one every 0.1 s as the service sends:
            # the robot follows it to its end.
            target=lambda: result.update(run_robot(robot_session, stop=stop, performer="p1", hold_after=None)),
            daemon=True,
        )
        robot.start()
        time.sleep(1.0)
        # The command is the performance itself, sent as the performer starts: a near-perfect imitation.
        command = ImitationCommand.pack(motion.values, robot="adonis", performer="p1", label="all", t0=0.0,
                                        dt=1.0 / motion.fps, channels=list(motion.channels))  # fmt: skip
        commands = hub.declare_publisher(keys.commands(robot="adonis"))
        commands.put(encode(command))
        # Another performer's command on the same robot key, after it: the robot watching p1 ignores it.
        bend = np.zeros((50, len(motion.channels)))
        bend[:, list(motion.channels).index("relbow rx")] = 90.0
        other = ImitationCommand.pack(bend, robot="adonis", performer="p2", label="bend", t0=0.0, dt=0.02,
                                      channels=list(motion.channels))  # fmt: skip
        commands.put(encode(other))
        stream_motion(hub, "p1", motion.values, list(motion.channels), motion.fps)
        time.sleep(1.5)
        stop.set()
        robot.join(timeout=10)
        sub.undeclare()
    scored = [s for s in states if s.imitation_rms_deg is not None]
    assert scored, "no state carried an imitation figure"
    assert scored[-1].imitation_rms_deg < 3.0 and (scored[-1].imitation_lag_s or 0.0) < 0.3, scored[-1]
    assert result["imitation_rms_deg"] < 3.0 and result["peak_speed_ratio"] < 1.5
    assert result["commands"] == 1 and result["commands_of_others"] == 1
