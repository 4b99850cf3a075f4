"""End-to-end latency and capacity of the streaming service on loopback.

The service runs as its own process (``primitives serve``) on the embedded default vocabulary;
this process streams synthetic performances at 120 Hz and listens to the events.

1. Latency: one performer; for every action event and imitation command, the time from
   publishing the frame that caused it to receiving the event (p50, p99). Baseline, side by
   side: the same frames through the performer pipeline in this process, without Zenoh.
2. The same latency with the frames sent as ROS 2 ``sensor_msgs/msg/JointState`` (CDR, with
   rmw_zenoh's attachment) on rmw_zenoh's key; beside it, in this process, the cost of taking a
   frame in (``Ingest.push`` of a native frame against ``Ingest.push_joint_state`` of the same
   frame as CDR), per frame.
3. Capacity: N performers at 120 Hz each for ``--seconds``; N is sustained when every frame
   is processed (status counters) and the backlog drains within 0.5 s of the last frame.

    python bench/service_bench.py [--seconds 8] [--max-performers 64] [--json]
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import single_thread

single_thread()

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from primitives.data.io.ros2 import JOINT_STATE, encode_joint_state, joint_name, joint_positions  # noqa: E402
from primitives.data.synthetic import default_training_set, perform  # noqa: E402
from primitives.segment.resampling import resample  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from primitives.vocab.vocabulary import Vocabulary  # noqa: E402
from service import keys  # noqa: E402
from service.codec import encode, parse  # noqa: E402
from service.ingest import Ingest  # noqa: E402
from service.pipeline import PerformerPipeline  # noqa: E402
from service.ros2 import Attachment, rmw_key  # noqa: E402
from service.schemas import (  # noqa: E402
    Frame,
    Status,
    layout_id,
)
from service.settings import PipelineSettings  # noqa: E402
from service.zconfig import zenoh_config  # noqa: E402

RATE = 120.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def status(session: zenoh.Session) -> Status:
    for _ in range(100):
        for reply in session.get(keys.status(instance="bench"), timeout=1.0):
            if reply.ok is not None:
                message = parse(reply.ok.payload.to_bytes())
                assert isinstance(message, Status)
                return message
        time.sleep(0.1)
    raise TimeoutError("service did not answer")


def baseline(vocab: Vocabulary, values: np.ndarray, lid: str) -> np.ndarray:
    pipeline = PerformerPipeline(vocab, "base")
    times = []
    for i, row in enumerate(values):
        t0 = time.perf_counter()
        pipeline.push(i, i / RATE, row)
        times.append(time.perf_counter() - t0)
    return np.array(times) * 1000


def native_frames(values: np.ndarray, lid: str, performer: str = "lat") -> list[tuple[bytes, bytes | None]]:
    """Each row as the service's own frame message."""
    return [
        (encode(Frame(performer=performer, seq=i, t=i / RATE, values=row.tolist(), layout=lid)), None)
        for i, row in enumerate(values)
    ]


def joint_states(values: np.ndarray, channels: tuple[str, ...]) -> list[tuple[bytes, bytes | None]]:
    """Each row as a CDR JointState (radians) with rmw_zenoh's attachment, sequence numbers from 0."""
    names = [joint_name(c) for c in channels]
    gid = Attachment.new_gid()
    return [
        (encode_joint_state(names, joint_positions(channels, row), i / RATE), Attachment(i, 0, gid).encode())
        for i, row in enumerate(values)
    ]


def intake(
    vocab: Vocabulary, native: list[tuple[bytes, bytes | None]], cdr: list[tuple[bytes, bytes | None]]
) -> dict[str, np.ndarray]:
    """Per-frame time (ms) of taking the same frames in natively and as JointState, side by side."""
    settings = PipelineSettings(commands=False)
    ingests = {"native": Ingest(vocab, settings), "joint_state": Ingest(vocab, settings)}
    times: dict[str, list[float]] = {"native": [], "joint_state": []}
    for (frame, _), (message, attachment) in zip(native, cdr, strict=True):
        t0 = time.perf_counter()
        ingests["native"].push("lat", frame)
        t1 = time.perf_counter()
        ingests["joint_state"].push_joint_state("lat", message, attachment)
        t2 = time.perf_counter()
        times["native"].append(t1 - t0)
        times["joint_state"].append(t2 - t1)
    assert ingests["native"].rejected == ingests["joint_state"].rejected == {}
    return {k: np.array(v) * 1000 for k, v in times.items()}


def latency(
    session: zenoh.Session, payloads: list[tuple[bytes, bytes | None]], key: str, performer: str = "lat"
) -> dict[str, np.ndarray]:
    sent: dict[int, float] = {}
    got: dict[str, list[float]] = {"action": [], "command": []}
    lock = threading.Lock()

    def on_event(sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        message = parse(sample.payload.to_bytes())
        seq = getattr(message, "seq", None)
        if getattr(message, "kind", "") == "command":
            seq = round(message.t0 * RATE)  # type: ignore[attr-defined]
        with lock:
            if seq in sent and getattr(message, "phase", "start") == "start":
                got[message.kind].append(now - sent[seq])  # type: ignore[attr-defined]

    subs = [session.declare_subscriber(keys.actions(performer=performer), on_event),
            session.declare_subscriber(keys.commands(robot="adonis"), on_event)]  # fmt: skip
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    time.sleep(0.5)
    start = time.perf_counter()
    for i, (payload, attachment) in enumerate(payloads):
        due = start + i / RATE
        while time.perf_counter() < due:
            time.sleep(max(0.0, due - time.perf_counter() - 0.0005))
        with lock:
            sent[i] = time.perf_counter()
        pub.put(payload, attachment=attachment)
    time.sleep(1.0)
    for s in subs:
        s.undeclare()
    pub.undeclare()
    return {k: np.array(v) * 1000 for k, v in got.items()}


def capacity(
    session: zenoh.Session, values: np.ndarray, lid: str, n: int, seconds: float
) -> tuple[bool, float, int, int, str]:
    before = status(session)
    names = [f"cap{n}-{k}" for k in range(n)]
    pubs = [
        session.declare_publisher(keys.frames(performer=p), congestion_control=zenoh.CongestionControl.BLOCK)
        for p in names
    ]
    frames = int(seconds * RATE)
    start = time.perf_counter()
    late = 0.0
    for i in range(frames):
        due = start + i / RATE
        now = time.perf_counter()
        if now < due:
            time.sleep(due - now)
        else:
            late = max(late, now - due)
        row = values[i % len(values)].tolist()
        for p, name in zip(pubs, names, strict=True):
            p.put(encode(Frame(performer=name, seq=i, t=i / RATE, values=row, layout=lid)))
    end = time.perf_counter()
    expected = before.frames + n * frames
    drained = None
    while time.perf_counter() - end < 10.0:
        s = status(session)
        if s.frames >= expected:
            drained = time.perf_counter() - end
            break
        time.sleep(0.02)
    for p in pubs:
        p.undeclare()
    processed = s.frames - before.frames
    overload = s.rejected.get("overload", 0) - before.rejected.get("overload", 0)
    why = []
    if drained is None or drained >= 0.5:
        why.append("backlog not drained within 0.5 s")
    if overload:
        why.append(f"{overload} frames refused for overload")
    if late >= 0.05:
        # The streamer itself fell behind: the run says nothing of the service.
        why.append(f"this process published up to {late * 1000:.0f} ms late")
    return not why, drained if drained is not None else float("inf"), processed, n * frames, "; ".join(why)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--max-performers", type=int, default=64)
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    args = parser.parse_args()
    report: dict[str, object] = {}
    motions, ranges = default_training_set()
    vocab = train(motions, ranges)
    folder = Path(tempfile.mkdtemp(prefix="service-bench-"))
    path = vocab.save(folder / "bench.vocab")
    # The synthetic performer runs at 60 fps; resample to the 120 Hz stream rate.
    test = perform(seed=50).motion
    values = resample(test.values, test.n_frames * 2)
    lid = layout_id(list(vocab.channels))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "primitives.cli",
            "serve",
            "--vocab",
            str(path),
            "--listen",
            endpoint,
            "--instance",
            "bench",
            "--ros2-joint-states",
            "--ros2-performer",
            "lat-ros2",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
            status(session)
            # 50 s of performance: enough action events (~130) that the p99 is not just the maximum.
            base = baseline(vocab, values[:6000], lid)
            native = native_frames(values[:6000], lid)
            lat = latency(session, native, keys.frames(performer="lat"))
            inside = status(session).latency_ms
            print("latency, one performer at 120 Hz (ms):")
            b50, b99 = np.percentile(base, [50, 99])
            print(f"  baseline, pipeline in-process (per frame): p50 {b50:.3f}  p99 {b99:.3f}")
            for kind, v in lat.items():
                if len(v):
                    p50, p90, p99 = np.percentile(v, [50, 90, 99])
                    print(f"  frame publish -> {kind} event ({len(v)} events): p50 {p50:.3f}  p90 {p90:.3f}  ", end="")
                    print(f"p99 {p99:.3f}  max {v.max():.3f}   (p99 / 5 ms target = {p99 / 5.0:.2f})")
                    report[f"e2e_{kind}_p50_ms"], report[f"e2e_{kind}_p99_ms"] = float(p50), float(p99)
            for kind, summary in inside.items():
                print(f"  inside the service, frame arrival -> {kind} published ({summary['n']:.0f} events): ", end="")
                print(f"p50 {summary['p50']:.3f}  p99 {summary['p99']:.3f}  max {summary['max']:.3f}")
                report[f"service_{kind}_p50_ms"], report[f"service_{kind}_p99_ms"] = summary["p50"], summary["p99"]
            cdr = joint_states(values[:6000], vocab.channels)
            taken = intake(vocab, native, cdr)
            ros2 = latency(session, cdr, rmw_key("/joint_states", JOINT_STATE), "lat-ros2")
            print("the same frames as ROS 2 JointState (CDR) on rmw_zenoh's key (ms):")
            n50, n99 = np.percentile(taken["native"], [50, 99])
            j50, j99 = np.percentile(taken["joint_state"], [50, 99])
            print(f"  in-process, per frame (decode, map, pipeline): native p50 {n50:.3f} p99 {n99:.3f}; ", end="")
            print(f"JointState p50 {j50:.3f} p99 {j99:.3f} (ratio p50 {j50 / n50:.2f})")
            report["intake_native_p50_ms"], report["intake_joint_state_p50_ms"] = float(n50), float(j50)
            for kind, v in ros2.items():
                if len(v):
                    p50, p99 = np.percentile(v, [50, 99])
                    native_p99 = report.get(f"e2e_{kind}_p99_ms", float("nan"))
                    print(
                        f"  JointState publish -> {kind} event ({len(v)} events): p50 {p50:.3f}  p99 {p99:.3f}  ",
                        end="",
                    )
                    print(f"(native p99 {native_p99:.3f})")
                    report[f"e2e_{kind}_p50_ms_joint_state"] = float(p50)
                    report[f"e2e_{kind}_p99_ms_joint_state"] = float(p99)
            print(f"capacity, {args.seconds:g} s at 120 Hz per performer:")
            best = 0
            n = 4
            while n <= args.max_performers:
                ok, drained, processed, sent, why = capacity(session, values, lid, n, args.seconds)
                verdict = "sustained" if ok else f"NOT sustained ({why})"
                print(f"  {n:>3} performers: {processed}/{sent} frames processed, ", end="")
                print(f"backlog drained in {drained:.3f} s -> {verdict}", flush=True)
                if not ok:
                    break
                best = n
                n *= 2 if n < 16 else 1
                if n == best:
                    n += 8
            print(f"sustained: {best} performers at 120 Hz (target >= 16: ratio {best / 16:.2f})")
            report["capacity_performers"] = best
            report["baseline_p50_ms"], report["baseline_p99_ms"] = float(b50), float(b99)
    finally:
        service.terminate()
        service.wait(timeout=20)
    if args.json:
        print(json.dumps(report))


if __name__ == "__main__":
    main()
