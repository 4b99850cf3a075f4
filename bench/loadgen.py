"""A load generator for the streaming service: many performers' frames at 120 Hz, on schedule.

The performers are split over ``generators`` processes (each its own Zenoh session), so that
publishing keeps up where one Python process would not. Every frame is encoded before the
clock starts (the service's own msgpack bytes, checked against ``service.codec.encode``), and
each process reports how late it ran: the lag of each tick's last put behind the tick's due
time. A capacity run whose generators fell behind says nothing of the service, and the
caller says so.

    from bench.loadgen import run_load
    report = run_load(endpoint, values, layout, names, seconds=5.0, generators=2)
"""

from __future__ import annotations

import multiprocessing
import time
from dataclasses import dataclass

import msgpack
import numpy as np

__all__ = ["LATE_S", "GeneratorReport", "LoadReport", "batch_payloads", "encode_frames", "run_load"]

#: A generator more than this far behind its schedule makes the run its own failure, seconds.
LATE_S = 0.05
_RATE = 120.0


@dataclass(frozen=True)
class GeneratorReport:
    """What one generator process sent and how late it ran (seconds behind schedule)."""

    performers: int
    frames: int
    lag_p50: float
    lag_p99: float
    lag_max: float


@dataclass(frozen=True)
class LoadReport:
    """All generators of one run."""

    generators: list[GeneratorReport]

    @property
    def frames(self) -> int:
        return sum(g.frames for g in self.generators)

    @property
    def lag_max(self) -> float:
        return max((g.lag_max for g in self.generators), default=0.0)

    @property
    def lag_p99(self) -> float:
        return max((g.lag_p99 for g in self.generators), default=0.0)

    @property
    def fell_behind(self) -> bool:
        return self.lag_max >= LATE_S


def encode_frames(values: np.ndarray, layout: str, name: str, n: int, offset: int) -> list[bytes]:
    """``n`` frames of performer ``name`` as the service's msgpack bytes, rows from ``offset`` on (cycling)."""
    from service.codec import encode
    from service.schemas import Frame

    template = Frame(performer=name, seq=0, t=0.0, values=values[0].tolist(), layout=layout).model_dump()
    rows = len(values)
    out = []
    for i in range(n):
        template["seq"], template["t"] = i, i / _RATE
        template["values"] = values[(offset + i) % rows].tolist()
        out.append(msgpack.packb(template, use_bin_type=True))
    check = Frame(
        performer=name, seq=n - 1, t=(n - 1) / _RATE, values=values[(offset + n - 1) % rows].tolist(), layout=layout
    )
    if out[-1] != encode(check):
        raise AssertionError("the generator's frames differ from service.codec.encode")
    return out


def batch_payloads(per_performer: list[list[bytes]]) -> list[bytes]:
    """One frame batch per tick: tick ``i`` holds frame ``i`` of every performer's encoded frames.

    The frames' bytes are joined under the batch's envelope (a msgpack array of maps is its
    elements' bytes one after the other), checked against ``service.codec.encode``.
    """
    from service.codec import encode, parse
    from service.schemas import Frame, FrameBatch

    packer = msgpack.Packer(use_bin_type=True)
    head = packer.pack_map_header(3) + packer.pack("v") + packer.pack(2) + packer.pack("kind") + packer.pack("frames")
    head += packer.pack("frames") + packer.pack_array_header(len(per_performer))
    out = [head + b"".join(frames[i] for frames in per_performer) for i in range(len(per_performer[0]))]
    first = [parse(frames[0], Frame) for frames in per_performer]
    if out[0] != encode(FrameBatch(frames=first)):  # type: ignore[arg-type]
        raise AssertionError("the generator's frame batches differ from service.codec.encode")
    return out


def _generate(
    endpoint: str,
    mode: str,
    keys_and_names: list[tuple[str, str]],
    values: np.ndarray,
    layout: str,
    frames: int,
    offsets: list[int],
    ready: multiprocessing.Queue,
    start_at: multiprocessing.Queue,
    results: multiprocessing.Queue,
    batch_key: str | None = None,
) -> None:
    import zenoh

    from service.zconfig import zenoh_config

    payloads = [
        encode_frames(values, layout, name, frames, off) for (_, name), off in zip(keys_and_names, offsets, strict=True)
    ]
    if batch_key is not None:
        # One message per tick with every performer's frame, on the batch key.
        payloads, keys_and_names = [batch_payloads(payloads)], [(batch_key, "")]
    with zenoh.open(zenoh_config(mode, connect=[endpoint])) as session:
        pubs = [
            session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
            for key, _ in keys_and_names
        ]
        ready.put(True)
        start = float(start_at.get())
        lags = np.zeros(frames)
        for i in range(frames):
            due = start + i / _RATE
            now = time.monotonic()
            if now < due:
                time.sleep(due - now)
            for pub, frames_of in zip(pubs, payloads, strict=True):
                pub.put(frames_of[i])
            lags[i] = max(0.0, time.monotonic() - due)
        for pub in pubs:
            pub.undeclare()
    p50, p99 = np.percentile(lags, [50, 99]) if frames else (0.0, 0.0)
    performers = len(offsets)
    results.put(GeneratorReport(performers, frames * performers, float(p50), float(p99), float(lags.max(initial=0.0))))


def run_load(
    endpoint: str,
    values: np.ndarray,
    layout: str,
    names: list[str],
    seconds: float,
    generators: int = 1,
    prefix: str = "primitives",
    mode: str = "peer",
    batch: bool = False,
) -> LoadReport:
    """Stream ``names`` at 120 Hz for ``seconds`` from ``generators`` processes; return their reports.

    Each performer starts at its own row of ``values`` (a different phase of the performance).
    ``batch``: each generator publishes one frame batch per tick with all its performers'
    frames (``keys.frame_batches``), as a capture stage would, instead of one message per frame.
    Returns once every generator has sent its last frame.
    """
    from service import keys

    if generators < 1:
        raise ValueError(f"generators must be >= 1, got {generators}")
    frames = int(seconds * _RATE)
    context = multiprocessing.get_context("spawn")  # a fresh interpreter each: no forked Zenoh threads
    ready, start_at, results = context.Queue(), context.Queue(), context.Queue()
    shares = [names[g::generators] for g in range(generators)]
    procs = []
    for share in shares:
        if not share:
            continue
        pairs = [(keys.frames(prefix, name), name) for name in share]
        offsets = [(37 * names.index(name)) % len(values) for name in share]
        batch_key = keys.frame_batches(prefix) if batch else None
        proc = context.Process(
            target=_generate,
            args=(endpoint, mode, pairs, values, layout, frames, offsets, ready, start_at, results, batch_key),
        )
        proc.start()
        procs.append(proc)
    try:
        for _ in procs:
            ready.get(timeout=120)
        time.sleep(0.5)  # the publishers' declarations reach the service
        start = time.monotonic() + 0.2
        for _ in procs:
            start_at.put(start)
        # A generator held back by a service that does not keep up takes longer than its schedule.
        reports = [results.get(timeout=3 * seconds + 120) for _ in procs]
    finally:
        for proc in procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.kill()
    return LoadReport(reports)
