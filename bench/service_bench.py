"""End-to-end latency and capacity of the streaming service on loopback.

The service runs as its own process (``primitives serve``) on a vocabulary of the embedded
default training set, at 120 fps like the streams (``--vocab-fps``; the synthetic performer's
own 60 fps gives a vocabulary that decides every 6 frames instead of 12); this process streams
synthetic performances at 120 Hz and listens to the events.

1. Latency: one performer; for every action event and imitation command, the time from
   publishing the frame that caused it to receiving the event (p50, p99). Baseline, side by
   side: the same frames through the performer pipeline in this process, without Zenoh. The
   performance lasts ``--latency-seconds`` (50 s: about 73 action events, so the p99 is one of
   the two largest; the JSON gives ``latency_action_events``).
2. The same latency with the frames sent as ROS 2 ``sensor_msgs/msg/JointState`` (CDR, with
   rmw_zenoh's attachment) on rmw_zenoh's key; beside it, in this process, the cost of taking a
   frame in (``Ingest.push`` of a native frame against ``Ingest.push_joint_state`` of the same
   frame as CDR), per frame.
3. Capacity: N performers at 120 Hz each for ``--seconds``, from the load generator
   (``bench/loadgen.py``: ``--generators`` processes, frames encoded before the clock starts);
   N is sustained when every frame is processed (status counters), the backlog drains within
   0.5 s of the last frame, and no frame is refused for overload. N doubles from 4 until it
   fails, then the gap is halved down to 4 performers. A generator more than 50 ms behind
   its schedule fails the run as its own failure, and the report says so
   (``capacity_limited_by_generator``). The service builds imitation commands only while a
   robot subscribes to them, so the search runs twice: with no robot (``capacity_performers``,
   a capture stage that recognizes), then with this process subscribed to the robot's commands
   (``capacity_performers_with_commands``: every performer imitated; the commands this
   process received over that search, ``capacity_commands_received``). Beside it, in this
   process, the worker's mean time per frame for 16 interleaved performers with and without
   commands (``worker_us_per_frame``, ``worker_us_per_frame_with_commands``). With
   ``--batch`` each generator publishes one frame batch per tick, all its performers' frames
   in one message (``keys.frame_batches``, as a capture stage would), and the JSON says
   ``batched``.
4. With ``--instances N [N ...]``: for each N, a Zenoh router, N service processes that are
   its clients (``--shard i/N`` when N > 1), and the generator and this process on the router;
   one performer's latency (``--scale-latency-seconds``) and the capacity as above, over all
   instances (``scale_out`` in the JSON, one object per N).

    python bench/service_bench.py [--seconds 8] [--max-performers 128] [--generators 1]
        [--latency-seconds 50] [--capacity-only] [--batch] [--instances 1 2] [--json]
"""

from __future__ import annotations

import argparse
import itertools
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

from bench import harness
from bench.common import single_thread

single_thread()

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from bench.loadgen import LoadReport, run_load  # noqa: E402
from primitives.data.io.ros2 import JOINT_STATE, encode_joint_state, joint_name, joint_positions  # noqa: E402
from primitives.data.synthetic import default_training_set, perform  # noqa: E402
from primitives.recognize.recognizer import OnlineRecognizer  # noqa: E402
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
#: Numbers the capacity runs, so that each run's performers are new to the service.
_RUNS = itertools.count()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def status(session: zenoh.Session, instance: str = "bench") -> Status:
    for _ in range(100):
        for reply in session.get(keys.status(instance=instance), timeout=1.0):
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


def worker_cost(
    vocab: Vocabulary, values: np.ndarray, lid: str, performers: int = 16, frames: int = 600
) -> dict[str, float]:
    """Mean worker time (us) per frame in this process, ``performers`` interleaved at their own
    phases, as the service's worker spends it: rounds of one frame per performer
    (``Ingest.push`` with ``defer``, then ``Ingest.settle`` for the round, then each command
    taken or dropped), with and without a robot listening, and one frame at a time without
    (``alone``, a round of one as with ``--round-frames 1``). The three alternate in blocks of
    60 frames."""
    streams = [
        native_frames(values[(np.arange(frames) + 37 * p) % len(values)], lid, f"w{p}") for p in range(performers)
    ]
    names = ("with_commands", "without", "alone")
    # A process's first decisions load the compiled kernels (Numba's cache): not a frame's cost.
    warm = Ingest(vocab, PipelineSettings())
    for f in range(min(frames, 3 * vocab.manifest.window_frames)):
        got = warm.push("warm", streams[0][f][0], defer=True)
        warm.settle([got])
        if got.pipeline is not None:
            got.pipeline.take_command()
    ingests = {name: Ingest(vocab, PipelineSettings()) for name in names}
    spent = dict.fromkeys(names, 0.0)
    for first in range(0, frames, 60):
        for name, ingest in ingests.items():
            t0 = time.perf_counter()
            for f in range(first, min(first + 60, frames)):
                if name == "alone":
                    for p, stream in enumerate(streams):
                        got = ingest.push(f"w{p}", stream[f][0], defer=True)
                        ingest.settle([got])
                        if got.pipeline is not None:
                            got.pipeline.drop_command()
                    continue
                taken = [ingest.push(f"w{p}", stream[f][0], defer=True) for p, stream in enumerate(streams)]
                ingest.settle(taken)
                for got in taken:
                    if got.pipeline is None:
                        continue
                    if name == "with_commands":
                        got.pipeline.take_command()
                    else:
                        got.pipeline.drop_command()
            spent[name] += time.perf_counter() - t0
    return {name: 1e6 * t / (frames * performers) for name, t in spent.items()}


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


def statuses(session: zenoh.Session, instances: list[str]) -> list[Status]:
    return [status(session, name) for name in instances]


def capacity(
    session: zenoh.Session,
    endpoint: str,
    instances: list[str],
    values: np.ndarray,
    lid: str,
    n: int,
    seconds: float,
    generators: int,
    mode: str = "peer",
    batch: bool = False,
) -> tuple[bool, float, int, int, str, LoadReport]:
    """N performers at 120 Hz from the load generator; whether the service(s) kept up, and why not.

    Every run's performers are new ones: a name used by an earlier run (whose pipeline lives
    until ``idle_seconds`` of silence) would see its frames, numbered from 0 again, refused as
    duplicates. A run in which any frame is refused, for any reason, is not sustained.
    """
    before = statuses(session, instances)
    names = [f"cap{next(_RUNS)}-{n}-{k}" for k in range(n)]
    load = run_load(endpoint, values, lid, names, seconds, generators, mode=mode, batch=batch)
    end = time.perf_counter()
    expected = sum(b.frames for b in before) + load.frames
    drained = None
    now = before
    while time.perf_counter() - end < 10.0:
        now = statuses(session, instances)
        if sum(x.frames for x in now) >= expected:
            drained = time.perf_counter() - end
            break
        time.sleep(0.02)
    processed = sum(x.frames for x in now) - sum(b.frames for b in before)
    refused = Counter[str]()
    for x in now:
        refused.update(x.rejected)
    for b in before:
        refused.subtract(b.rejected)
    why = []
    if drained is None or drained >= 0.5:
        why.append("backlog not drained within 0.5 s")
    if refused["overload"]:
        why.append(f"{refused['overload']} frames refused for overload")
    others = {reason: count for reason, count in refused.items() if count > 0 and reason != "overload"}
    if others:
        why.append(f"frames refused: {others}")
    if load.fell_behind:
        # The generator itself fell behind: the run says nothing of the service.
        why.append(f"the load generator ran up to {load.lag_max * 1000:.0f} ms late (its own failure)")
    return not why, drained if drained is not None else float("inf"), processed, load.frames, "; ".join(why), load


def search_capacity(
    session: zenoh.Session,
    endpoint: str,
    instances: list[str],
    values: np.ndarray,
    lid: str,
    seconds: float,
    most: int,
    generators: int,
    mode: str = "peer",
    batch: bool = False,
) -> tuple[int, bool]:
    """The most performers sustained: doubling from 4, then halving the gap to 4 performers.

    Returns the count and whether the search ended on a failure of the generator's own.
    """
    best, worst = 0, most + 1
    n = 4
    own = False
    while n <= most and worst - best > 4:
        ok, drained, processed, sent, why, load = capacity(
            session, endpoint, instances, values, lid, n, seconds, generators, mode, batch
        )
        verdict = "sustained" if ok else f"NOT sustained ({why})"
        print(f"  {n:>3} performers: {processed}/{sent} frames processed, backlog drained in {drained:.3f} s, ", end="")
        print(f"generator lag p99 {load.lag_p99 * 1000:.1f} ms -> {verdict}", flush=True)
        if ok:
            best = n
        else:
            worst = n
            own = load.fell_behind
        n = min(2 * n, most) if worst > most else (best + worst) // 2
        if n in (best, worst):
            break
    return best, own


def _serve(vocab_path: Path, instance: str, *zenoh_args: str, ros2: bool = False) -> subprocess.Popen[bytes]:
    args = [sys.executable, "-m", "primitives.cli", "serve", "--vocab", str(vocab_path), "--instance", instance]
    if ros2:
        args += ["--ros2-joint-states", "--ros2-performer", "lat-ros2"]
    return subprocess.Popen([*args, *zenoh_args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def scale_out(
    vocab_path: Path, values: np.ndarray, lid: str, counts: list[int], args: argparse.Namespace
) -> list[dict[str, object]]:
    """For each instance count N: a router, N services (``--shard i/N``, clients of the router),
    the load generator and this process on the router; capacity and one performer's latency."""
    rows: list[dict[str, object]] = []
    for count in counts:
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        procs = [
            subprocess.Popen(
                [sys.executable, "-m", "primitives.cli", "router", "--listen", endpoint],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        ]
        names = [f"bench-{i}" for i in range(count)]
        try:
            time.sleep(1.0)
            for i, name in enumerate(names):
                shard = ["--shard", f"{i}/{count}"] if count > 1 else []
                procs.append(_serve(vocab_path, name, "--connect", endpoint, "--mode", "client", *shard))
            with zenoh.open(zenoh_config("client", connect=[endpoint])) as session:
                statuses(session, names)
                print(f"{count} instance(s) behind one router:")
                lat = latency(
                    session,
                    native_frames(values[: int(RATE * args.scale_latency_seconds)], lid),
                    keys.frames(performer="lat"),
                )
                row: dict[str, object] = {"instances": count}
                for kind, v in lat.items():
                    if len(v):
                        p50, p99 = np.percentile(v, [50, 99])
                        print(f"  frame publish -> {kind} event ({len(v)} events): p50 {p50:.3f}  p99 {p99:.3f}")
                        row[f"e2e_{kind}_p50_ms"], row[f"e2e_{kind}_p99_ms"] = float(p50), float(p99)
                best, own = search_capacity(
                    session,
                    endpoint,
                    names,
                    values,
                    lid,
                    args.seconds,
                    args.max_performers,
                    args.generators,
                    "client",
                    args.batch,
                )
                shares = [x.frames for x in statuses(session, names)]
                print(
                    f"  sustained: {best} performers at 120 Hz over {count} instance(s); frames per instance {shares}"
                )
                row["capacity_performers"], row["capacity_limited_by_generator"] = best, own
                row["frames_per_instance"] = shares
                rows.append(row)
        finally:
            for proc in reversed(procs):
                proc.terminate()
            for proc in procs:
                proc.wait(timeout=20)
    return rows


def performance(fps: float, seconds: float | None = None) -> np.ndarray:
    """Synthetic performance at ``fps``, resampled to the 120 Hz stream rate: the test
    performance (seed 50) whole, or ``seconds`` of it and, beyond its 101 s, of the next seeds'."""
    parts: list[np.ndarray] = []
    needed = 1 if seconds is None else max(1, round(seconds * RATE))
    seed = 50
    while sum(len(p) for p in parts) < needed:
        motion = perform(seed=seed, fps=fps).motion
        parts.append(resample(motion.values, round(motion.n_frames * RATE / fps)))
        seed += 1
    return parts[0] if seconds is None else np.concatenate(parts)[:needed]


def latency_phases(
    session: zenoh.Session, vocab: Vocabulary, values: np.ndarray, lid: str, report: dict[str, object]
) -> None:
    """Phases 1 and 2: one performer's latency over ``values``, native and as JointState, with their baselines."""
    base = baseline(vocab, values, lid)
    native = native_frames(values, lid)
    lat = latency(session, native, keys.frames(performer="lat"))
    report["latency_seconds"] = len(values) / RATE
    report["latency_action_events"] = len(lat["action"])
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
    cdr = joint_states(values, vocab.channels)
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
    report["baseline_p50_ms"], report["baseline_p99_ms"] = float(b50), float(b99)


def main() -> None:
    parser = harness.parser(__doc__, mocap=False)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--max-performers", type=int, default=128)
    parser.add_argument("--generators", type=int, default=1, help="load generator processes (default 1)")
    parser.add_argument(
        "--instances",
        type=int,
        nargs="+",
        default=None,
        metavar="N",
        help="also run N service processes behind one router (--shard i/N), for each N given",
    )
    parser.add_argument(
        "--scale-latency-seconds", type=float, default=20.0, help="one performer's latency run per instance count"
    )
    parser.add_argument(
        "--latency-seconds",
        type=float,
        default=50.0,
        help="length of the latency phases' performance (default 50 s, about 73 action events; longer "
        "runs take further synthetic performances after the first, so that the p99 is not the maximum)",
    )
    parser.add_argument("--capacity-only", action="store_true", help="skip the latency phases (1 and 2)")
    parser.add_argument(
        "--batch",
        action="store_true",
        help="capacity phases: each generator sends one frame batch per tick (keys.frame_batches) "
        "instead of one message per frame",
    )
    parser.add_argument(
        "--vocab-fps",
        type=float,
        default=RATE,
        help="frame rate of the synthetic training performances (default: the 120 Hz stream rate; "
        "60, the performer's own rate, gives a vocabulary that decides twice as often per frame)",
    )
    args = harness.parse(parser)
    report: dict[str, object] = {"vocab_fps": args.vocab_fps, "batched": args.batch}
    motions, ranges = default_training_set(fps=args.vocab_fps)
    vocab = train(motions, ranges)
    folder = Path(tempfile.mkdtemp(prefix="service-bench-"))
    path = vocab.save(folder / "bench.vocab")
    # The test performance at the vocabulary's rate, resampled to the 120 Hz stream rate.
    values = performance(args.vocab_fps)
    print(f"vocabulary at {args.vocab_fps:g} fps: a decision every {OnlineRecognizer(vocab).every} frames")
    lid = layout_id(list(vocab.channels))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = _serve(path, "bench", "--listen", endpoint, ros2=True)
    try:
        with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
            status(session)
            if not args.capacity_only:
                latency_phases(session, vocab, performance(args.vocab_fps, args.latency_seconds), lid, report)
            cost = worker_cost(vocab, values, lid)
            print(
                f"worker time per frame in this process, 16 performers in rounds: {cost['without']:.0f} us without "
                f"a robot listening, {cost['with_commands']:.0f} us with every performer imitated "
                f"(ratio {cost['with_commands'] / cost['without']:.2f}); one frame at a time {cost['alone']:.0f} us "
                f"(rounds {cost['alone'] / cost['without']:.2f}x faster)"
            )
            report["worker_us_per_frame"] = cost["without"]
            report["worker_us_per_frame_with_commands"] = cost["with_commands"]
            report["worker_us_per_frame_alone"] = cost["alone"]
            print(
                f"capacity, {args.seconds:g} s at 120 Hz per performer, from {args.generators} generator process(es)"
                + (", one frame batch per tick:" if args.batch else ":")
            )

            def search() -> tuple[int, bool]:
                return search_capacity(
                    session, endpoint, ["bench"], values, lid, args.seconds, args.max_performers, args.generators,
                    batch=args.batch,
                )  # fmt: skip

            best, own = search()
            print(f"sustained: {best} performers at 120 Hz (target >= 100: ratio {best / 100:.2f})")
            report["capacity_limited_by_generator"] = own
            report["capacity_performers"] = best
            received = [0]
            robot = session.declare_subscriber(
                keys.commands(robot="adonis"), lambda _: received.__setitem__(0, received[0] + 1)
            )
            time.sleep(0.5)  # the service learns that a robot listens
            print("capacity with a robot subscribed to the commands (every performer imitated):")
            best, own = search()
            robot.undeclare()
            print(f"sustained: {best} performers at 120 Hz with commands ({received[0]} commands received)")
            report["capacity_commands_received"] = received[0]
            report["capacity_performers_with_commands"] = best
            report["capacity_with_commands_limited_by_generator"] = own
    finally:
        service.terminate()
        service.wait(timeout=20)
    if args.instances:
        report["scale_out"] = scale_out(path, values, lid, args.instances, args)
    harness.finish(args, report)


if __name__ == "__main__":
    main()
