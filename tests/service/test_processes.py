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
