"""A hostile network against one ``primitives serve``: malformed input, a flood of performers, status under load.

The service runs as its own process on the embedded default vocabulary, on loopback. Three runs:

1. **Malformed**: ``--malformed`` messages (``--rate`` per second) of every kind of :mod:`clients.fuzz` (random bytes,
   truncated msgpack, wrong types, NaN, huge angles, unknown layouts, 64 KiB+ payloads, bad ids,
   ...) interleaved with a good performer's stream. Every one must be counted by its reason,
   none as ``internal``, no traceback in the service's log, and the good performer's action
   events must be those of a clean run (the same frames through the service's ingest offline).
2. **Flood**: ``--flood`` new performer ids, one valid frame each, published by another process
   as fast as it can, while a legitimate performer streams at 120 Hz. Reported: the service's
   resident memory before, at its peak and after (bounded by ``--max-performers``), what was
   admitted and refused, and the legitimate performer's frame-to-action-event latency.
3. **Status**: status queries in a tight loop (``--queries``) while performers come and go
   (new ids at 150/s, evicted after 5 s idle): every query must be answered, every reply under
   the codec's 64 KiB.

    python bench/soak.py [--malformed 100000] [--flood 100000] [--queries 10000] [--json]
"""

from __future__ import annotations

import multiprocessing
import os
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

from clients.fuzz import KINDS, hostile_messages  # noqa: E402
from clients.stream import wait_matched  # noqa: E402
from primitives.data.synthetic import default_training_set, perform  # noqa: E402
from primitives.segment.resampling import resample  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from service import keys  # noqa: E402
from service.codec import MAX_PAYLOAD, encode, parse  # noqa: E402
from service.ingest import Ingest  # noqa: E402
from service.schemas import ActionEvent, Frame, Status, layout_id  # noqa: E402
from service.settings import PipelineSettings  # noqa: E402
from service.zconfig import zenoh_config  # noqa: E402

RATE = 120.0
BLOCK = zenoh.CongestionControl.BLOCK


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rss_mb(pid: int) -> float:
    """Resident memory of a process, MB (Linux /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for process {pid}")


def cpu_seconds(pid: int) -> float:
    """User and system CPU time a process has used so far, seconds (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    # utime and stime are fields 14 and 15 of stat(5); after the command's ")" they are 12 and 13.
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Service:
    """``primitives serve`` in a process of its own, its log kept."""

    def __init__(self, vocab_path: Path, endpoint: str, *flags: str) -> None:
        self.log = tempfile.NamedTemporaryFile(prefix="soak-service-", suffix=".log", delete=False)
        command = [sys.executable, "-m", "primitives.cli", "serve", "--vocab", str(vocab_path)]
        command += ["--listen", endpoint, "--instance", "soak", *flags]
        self.process = subprocess.Popen(command, stdout=self.log, stderr=subprocess.STDOUT)

    def stop(self) -> str:
        self.process.terminate()
        self.process.wait(timeout=60)
        self.log.close()
        return Path(self.log.name).read_text(errors="replace")


def status(session: zenoh.Session, query: str = "", tries: int = 100) -> tuple[Status, int]:
    for _ in range(tries):
        for reply in session.get(keys.status(instance="soak") + query, timeout=2.0):
            if reply.ok is not None:
                payload = reply.ok.payload.to_bytes()
                message = parse(payload)
                assert isinstance(message, Status)
                return message, len(payload)
        time.sleep(0.1)
    raise TimeoutError("service did not answer")


def wait_processed(session: zenoh.Session, total: int, timeout: float = 300.0) -> Status:
    """The status once frames + rejections reach ``total`` (or the timeout)."""
    deadline = time.monotonic() + timeout
    while True:
        s, _ = status(session)
        if s.frames + sum(s.rejected.values()) >= total or time.monotonic() > deadline:
            return s
        time.sleep(0.2)


def clean_events(values: np.ndarray, lid: str, vocab_path: Path) -> list[tuple[str, str, int]]:
    from primitives.vocab.vocabulary import Vocabulary

    ingest = Ingest(Vocabulary.load(vocab_path), PipelineSettings())
    out: list[tuple[str, str, int]] = []
    for i, row in enumerate(values):
        got = ingest.push("good", encode(Frame(performer="good", seq=i, t=i / RATE, values=row.tolist(), layout=lid)))
        out += [(e.phase, e.label, e.seq) for e in got.actions]
    return out


def malformed(
    session: zenoh.Session, vocab_path: Path, channels: list[str], values: np.ndarray, n: int, rate: float
) -> dict:
    lid = layout_id(channels)
    before, _ = status(session)
    events: list[tuple[str, str, int]] = []
    lock = threading.Lock()

    def on_action(sample: zenoh.Sample) -> None:
        message = parse(sample.payload.to_bytes())
        assert isinstance(message, ActionEvent)
        with lock:
            events.append((message.phase, message.label, message.seq))

    sub = session.declare_subscriber(keys.actions(performer="good"), on_action)
    good = session.declare_publisher(keys.frames(performer="good"), congestion_control=BLOCK)
    wait_matched(good)
    time.sleep(0.5)  # and the service's route back to the action subscriber
    hostile = hostile_messages(channels, n, seed=11)
    per_frame = n // len(values) + 1
    expected: Counter[str] = Counter()
    started = time.perf_counter()
    sent = 0
    for i, row in enumerate(values):
        # Paced: a service that falls behind drops frames as overload (by design, counted), and
        # this run is about every message's reason.
        pause = started + sent / rate - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        good.put(encode(Frame(performer="good", seq=i, t=i / RATE, values=row.tolist(), layout=lid)))
        for _ in range(per_frame):
            bad = next(hostile, None)
            if bad is None:
                break
            session.put(keys.frames(performer=bad.performer), bad.payload, congestion_control=BLOCK)
            expected[bad.reason] += 1
            sent += 1
    send_s = time.perf_counter() - started
    after = wait_processed(session, before.frames + sum(before.rejected.values()) + len(values) + sent)
    time.sleep(1.5)  # the last action events
    good.undeclare()
    sub.undeclare()
    counted = {r: after.rejected.get(r, 0) - before.rejected.get(r, 0) for r in set(after.rejected) | set(expected)}
    counted = {r: c for r, c in counted.items() if c}
    clean = clean_events(values, lid, vocab_path)
    with lock:
        got = list(events)
    # The service ends the open action at eviction or shutdown; compare what a clean run published.
    same = got[: len(clean)] == clean
    return {
        "messages": sent,
        "kinds": len(KINDS),
        "send_s": round(send_s, 1),
        "expected_by_reason": dict(expected),
        "counted_by_reason": counted,
        "all_counted_by_reason": counted == dict(expected),
        "internal": after.rejected.get("internal", 0),
        "good_frames": after.frames - before.frames,
        "good_events_identical": same,
        "good_events": len(got),
    }


def _flood(endpoint: str, n: int, lid: str, n_channels: int, done: multiprocessing.Event) -> None:  # type: ignore[valid-type]
    with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
        time.sleep(0.5)
        row = [0.0] * n_channels
        for i in range(n):
            name = f"flood-{i}"
            payload = encode(Frame(performer=name, seq=0, t=0.0, values=row, layout=lid))
            session.put(keys.frames(performer=name), payload, congestion_control=BLOCK)
        time.sleep(0.5)
    done.set()  # type: ignore[attr-defined]


def flood(session: zenoh.Session, endpoint: str, pid: int, channels: list[str], values: np.ndarray, n: int) -> dict:
    lid = layout_id(channels)
    before, _ = status(session)
    rss_before = rss_mb(pid)
    sent: dict[int, float] = {}
    latencies: list[float] = []
    lock = threading.Lock()

    def on_action(sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        message = parse(sample.payload.to_bytes())
        assert isinstance(message, ActionEvent)
        with lock:
            if message.phase == "start" and message.seq in sent:
                latencies.append(now - sent[message.seq])

    sub = session.declare_subscriber(keys.actions(performer="legit"), on_action)
    pub = session.declare_publisher(keys.frames(performer="legit"), congestion_control=BLOCK)
    wait_matched(pub)
    time.sleep(0.5)  # and the service's route back to the action subscriber
    context = multiprocessing.get_context("spawn")
    done = context.Event()
    flooder = context.Process(target=_flood, args=(endpoint, n, lid, len(channels), done))
    flooder.start()
    peak = rss_before
    start = time.perf_counter()
    i = 0
    flood_started = time.monotonic()
    while not done.is_set() or i < RATE * 3:  # 3 s of stream at least, through the whole flood
        due = start + i / RATE
        while time.perf_counter() < due:
            time.sleep(max(0.0, due - time.perf_counter() - 0.0005))
        row = values[i % len(values)]
        payload = encode(Frame(performer="legit", seq=i, t=i / RATE, values=row.tolist(), layout=lid))
        with lock:
            sent[i] = time.perf_counter()
        pub.put(payload)
        if i % 12 == 0:
            peak = max(peak, rss_mb(pid))
        i += 1
    flood_s = time.monotonic() - flood_started
    flooder.join(30)
    time.sleep(1.0)
    after = wait_processed(session, before.frames + sum(before.rejected.values()) + n + i, timeout=120)
    pub.undeclare()
    sub.undeclare()
    ms = np.array(latencies) * 1000.0
    refused = {r: after.rejected.get(r, 0) - before.rejected.get(r, 0) for r in ("capacity", "rate", "overload")}
    return {
        "new_performers": n,
        "flood_s": round(flood_s, 1),
        "admitted": after.frames - before.frames - i,
        "refused": refused,
        "live_after": after.n_performers,
        "rss_mb": {"before": round(rss_before, 1), "peak": round(peak, 1), "after": round(rss_mb(pid), 1)},
        "legit_frames": i,
        "legit_events": len(ms),
        # Inside the service (frame arrival in Zenoh's callback -> event published), every
        # performer's action events over the run: the flood's first ones, which wait, included.
        "service_action_latency_ms": after.latency_ms.get("action"),
        "legit_latency_ms": {
            "p50": round(float(np.percentile(ms, 50)), 2) if len(ms) else None,
            "p99": round(float(np.percentile(ms, 99)), 2) if len(ms) else None,
            "max": round(float(ms.max()), 2) if len(ms) else None,
        },
    }


def status_loop(session: zenoh.Session, channels: list[str], queries: int) -> dict:
    lid = layout_id(channels)
    row = [0.0] * len(channels)
    stop = threading.Event()

    def churn() -> None:  # 150 new performers a second; evicted after 5 s idle
        k = 0
        while not stop.is_set():
            name = f"churn-{k}"
            frame = Frame(performer=name, seq=0, t=0.0, values=row, layout=lid)
            session.put(keys.frames(performer=name), encode(frame), congestion_control=BLOCK)
            k += 1
            time.sleep(1 / 150)

    worker = threading.Thread(target=churn)
    worker.start()
    unanswered = 0
    largest = 0
    started = time.perf_counter()
    for q in range(queries):
        query = "" if q % 3 == 0 else (f"?page={q % 5}" if q % 3 == 1 else f"?performer=churn-{q // 3}")
        replies = [r for r in session.get(keys.status(instance="soak") + query, timeout=2.0) if r.ok is not None]
        if not replies:
            unanswered += 1
            continue
        largest = max(largest, len(replies[0].ok.payload.to_bytes()))  # type: ignore[union-attr]
    seconds = time.perf_counter() - started
    stop.set()
    worker.join()
    final, _ = status(session)
    return {
        "queries": queries,
        "unanswered": unanswered,
        "largest_reply_bytes": largest,
        "under_codec_limit": largest <= MAX_PAYLOAD,
        "queries_per_s": round(queries / seconds, 1),
        "evicted": final.performers_evicted,
    }


def main() -> None:
    parser = harness.parser(__doc__, mocap=False)
    parser.add_argument("--malformed", type=int, default=100_000, help="malformed messages")
    parser.add_argument("--rate", type=float, default=3000.0, help="malformed messages per second")
    parser.add_argument("--flood", type=int, default=100_000, help="new performer ids in the flood")
    parser.add_argument("--queries", type=int, default=10_000, help="status queries")
    parser.add_argument("--max-performers", type=int, default=1000, help="the service's --max-performers")
    args = harness.parse(parser)
    motions, ranges = default_training_set()
    vocab = train(motions, ranges)
    folder = Path(tempfile.mkdtemp(prefix="soak-"))
    path = vocab.save(folder / "soak.vocab")
    channels = list(vocab.channels)
    test = perform(seed=60).motion
    values = resample(test.values, test.n_frames * 2)[:3000]
    report: dict[str, object] = {"max_performers": args.max_performers}
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    flags = ["--max-performers", str(args.max_performers), "--idle-seconds", "5"]
    service = Service(path, endpoint, *flags)
    log = ""
    try:
        with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
            status(session)
            report["malformed"] = m = malformed(session, path, channels, values, args.malformed, args.rate)
            print(f"malformed: {m['messages']} messages of {m['kinds']} kinds sent in {m['send_s']} s; ", end="")
            print(f"counted by reason as sent: {m['all_counted_by_reason']}; internal {m['internal']}; ", end="")
            print(f"good stream identical to a clean run: {m['good_events_identical']} ({m['good_events']} events)")
            time.sleep(6.0)  # the malformed run's performers are evicted (5 s idle)
            report["flood"] = f = flood(session, endpoint, service.process.pid, channels, values, args.flood)
            print(f"flood: {f['new_performers']} new ids in {f['flood_s']} s; admitted {f['admitted']}, ", end="")
            print(f"refused {f['refused']}; RSS MB {f['rss_mb']}; legit performer {f['legit_frames']} frames, ", end="")
            print(f"{f['legit_events']} events, latency ms {f['legit_latency_ms']}")
            report["status"] = s = status_loop(session, channels, args.queries)
            print(f"status: {s['queries']} queries at {s['queries_per_s']}/s while performers come and go: ", end="")
            print(f"{s['unanswered']} unanswered, largest reply {s['largest_reply_bytes']} bytes")
    finally:
        log = service.stop()
    tracebacks = log.count("Traceback")
    report["service_tracebacks"] = tracebacks
    report["service_exit"] = service.process.returncode
    print(f"service log: {tracebacks} tracebacks; exit status {service.process.returncode}")
    harness.finish(args, report)


if __name__ == "__main__":
    main()
