"""Scale-out: a router and two sharded service processes share the performers (loopback only)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import zenoh

from primitives.data.synthetic import perform
from primitives.vocab.vocabulary import Vocabulary
from service import keys
from service.codec import parse
from service.schemas import Status
from service.zconfig import zenoh_config
from tests.service.conftest import free_port


def spawn(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "primitives.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )


def status_of(session: zenoh.Session, instance: str, timeout: float = 20.0) -> Status:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for reply in session.get(keys.status(instance=instance), timeout=1.0):
            if reply.ok is not None:
                message = parse(reply.ok.payload.to_bytes())
                assert isinstance(message, Status)
                return message
        time.sleep(0.2)
    raise TimeoutError(f"no status from {instance}")


def stop(process: subprocess.Popen[bytes]) -> str:
    process.send_signal(signal.SIGTERM)
    try:
        out, _ = process.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        process.kill()
        out, _ = process.communicate()
    return out.decode(errors="replace")


def kill(process: subprocess.Popen[bytes]) -> str:
    """``kill -9``; what the process printed."""
    process.kill()
    out, _ = process.communicate(timeout=20)
    return out.decode(errors="replace")


def test_two_services_behind_a_router_share_the_performers(synthetic_vocab: Vocabulary, tmp_path: Path) -> None:
    from clients.stream import stream_motion

    vocab_file = synthetic_vocab.save(tmp_path / "v.vocab")
    router = f"tcp/127.0.0.1:{free_port()}"
    processes = [spawn("router", "--listen", router)]
    try:
        time.sleep(1.0)
        for i in range(2):
            processes.append(
                spawn(
                    "serve", "--vocab", str(vocab_file), "--connect", router, "--instance", f"s{i}", "--shard", f"{i}/2"
                )
            )
        with zenoh.open(zenoh_config("peer", connect=[router])) as session:
            for i in range(2):
                status_of(session, f"s{i}", timeout=60)
            motion = perform(seed=40).motion
            performers = [f"dancer-{k}" for k in range(6)]
            for p in performers:
                stream_motion(session, p, motion.values[:300], list(motion.channels), motion.fps, speed=0)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                statuses = [status_of(session, f"s{i}") for i in range(2)]
                if sum(s.frames for s in statuses) >= 300 * len(performers):
                    break
                time.sleep(0.2)
            owners = {p: [s.instance for s in statuses if p in s.performers] for p in performers}
            assert all(len(o) == 1 for o in owners.values()), owners
            assert {o[0] for o in owners.values()} == {"s0", "s1"}
            assert all(s.performers[p]["frames"] == 300 for s in statuses for p in s.performers)
            assert all(not s.rejected for s in statuses)
    finally:
        logs = [stop(p) for p in reversed(processes)]
    assert any("stopped:" in log for log in logs), logs


def test_service_and_robot_killed_and_restarted_mid_stream(synthetic_vocab: Vocabulary, tmp_path: Path) -> None:
    """kill -9 of the service: recognition resumes within one window of its restart and the robot
    holds its posture meanwhile; kill -9 of the robot: the service goes on unaffected."""
    import threading

    import numpy as np

    from service.codec import encode
    from service.schemas import ActionEvent, Frame, RobotState, layout_id

    vocab_file = synthetic_vocab.save(tmp_path / "v.vocab")
    router = f"tcp/127.0.0.1:{free_port()}"
    serve = ("serve", "--vocab", str(vocab_file), "--connect", router)
    processes = {"router": spawn("router", "--listen", router)}
    time.sleep(1.0)
    processes["service"] = spawn(*serve)
    processes["robot"] = spawn("robot", "--connect", router, "--state-rate", "20")
    motion = perform(seed=41).motion
    lid = layout_id(list(motion.channels))
    window = synthetic_vocab.manifest.window_frames
    actions: list[tuple[float, ActionEvent]] = []
    states: list[tuple[float, RobotState]] = []
    lock = threading.Lock()

    def on_action(sample: zenoh.Sample) -> None:
        message = parse(sample.payload.to_bytes())
        assert isinstance(message, ActionEvent)
        with lock:
            actions.append((time.monotonic(), message))

    def on_state(sample: zenoh.Sample) -> None:
        message = parse(sample.payload.to_bytes())
        assert isinstance(message, RobotState)
        with lock:
            states.append((time.monotonic(), message))

    try:
        with zenoh.open(zenoh_config("peer", connect=[router])) as session:
            status_of(session, "service-0", timeout=60)
            subs = [
                session.declare_subscriber(keys.actions(performer="p"), on_action),
                session.declare_subscriber(keys.robot_state(robot="adonis"), on_state),
            ]
            block = zenoh.CongestionControl.BLOCK
            pub = session.declare_publisher(keys.frames(performer="p"), congestion_control=block)
            seq = 0

            def play(seconds: float) -> None:
                nonlocal seq
                start = time.monotonic()
                while time.monotonic() - start < seconds:
                    row = motion.values[seq % motion.n_frames]
                    pub.put(encode(Frame(performer="p", seq=seq, t=seq / motion.fps, values=row.tolist(), layout=lid)))
                    seq += 1
                    time.sleep(1.0 / motion.fps)

            play(3.0)
            with lock:
                assert actions and states, "no actions or no robot state before the faults"
            kill(processes["service"])
            killed_at = time.monotonic()
            play(3.5)  # nobody recognizes these
            with lock:
                # No command for 1 s (the robot's --hold-after), then braking: it holds still.
                held = [s.positions for t, s in states if t > killed_at + 2.0]
            assert len(held) >= 10
            assert float(np.max(np.abs(np.diff(np.array(held), axis=0)))) < 0.5  # degrees per state
            processes["service"] = spawn(*serve)
            status_of(session, "service-0", timeout=60)
            resumed_from = seq
            play(3.0)
            with lock:
                after = [a for t, a in actions if a.seq >= resumed_from and a.phase == "start"]
            assert after, "recognition did not resume"
            assert after[0].seq - resumed_from <= window + 5, (after[0].seq, resumed_from, window)
            kill(processes["robot"])
            robot_killed = seq
            play(1.5)
            processes["robot"] = spawn("robot", "--connect", router, "--state-rate", "20")
            respawned = time.monotonic()
            play(3.0)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                with lock:
                    if states[-1][0] > respawned:
                        break
                time.sleep(0.1)
            pub.undeclare()
            for sub in subs:
                sub.undeclare()
            status = status_of(session, "service-0")
            assert status.frames >= seq - resumed_from - 5 and "internal" not in status.rejected
            with lock:
                assert [a for t, a in actions if a.seq >= robot_killed], "the service stopped with the robot"
                assert states[-1][0] > respawned  # the restarted robot reports again
    finally:
        logs = {name: stop(p) for name, p in reversed(processes.items())}
    assert "Traceback" not in logs["service"], logs["service"]


def test_sigterm_mid_burst_leaves_every_frame_counted(synthetic_vocab: Vocabulary, tmp_path: Path) -> None:
    """60,000 frames in batches, SIGTERM when half are sent: the final counters (frames accepted
    and refused by reason, ``shutdown`` among them) add up to every frame the client sent."""
    import json

    from service.codec import encode
    from service.schemas import Frame, FrameBatch, layout_id

    vocab_file = synthetic_vocab.save(tmp_path / "v.vocab")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = spawn("serve", "--vocab", str(vocab_file), "--connect", endpoint, "--instance", "s0")
    try:
        with zenoh.open(zenoh_config("peer", listen=[endpoint])) as session:
            status_of(session, "s0", timeout=60)
            pub = session.declare_publisher(keys.frame_batches(), congestion_control=zenoh.CongestionControl.BLOCK)
            row, lid = [0.0] * len(synthetic_vocab.channels), layout_id(synthetic_vocab.channels)
            n_batches, per_batch, n_performers = 60, 1000, 50
            batches = [
                encode(
                    FrameBatch(
                        frames=[
                            Frame(performer=f"p{j % n_performers}", seq=seq, t=seq / 120.0, values=row, layout=lid)
                            for j in range(per_batch)
                            for seq in [b * (per_batch // n_performers) + j // n_performers]
                        ]
                    )
                )
                for b in range(n_batches)
            ]
            for i, batch in enumerate(batches):
                pub.put(batch)
                if i == n_batches // 2:
                    service.send_signal(signal.SIGTERM)
            out, _ = service.communicate(timeout=60)
    finally:
        if service.poll() is None:
            service.kill()
            service.communicate()
    log = out.decode(errors="replace")
    assert service.returncode == 0, log[-2000:]
    final = json.loads(log.split("stopped: ")[-1].splitlines()[0])
    assert final["frames"] + sum(final["rejected"].values()) == n_batches * per_batch, final["rejected"]
    assert final["frames"] > 0 and final["rejected"].get("shutdown", 0) > 0 and "internal" not in final["rejected"]
