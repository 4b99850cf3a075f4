"""The dashboard under load: 50 performers at 120 Hz through one service, a browser's stream of updates.

``primitives serve`` and ``primitives dashboard`` run as processes of their own on loopback
with the embedded default vocabulary; ``--performers`` performers stream at 120 Hz from load
generator processes (:mod:`bench.loadgen`). Three phases side by side in one run, each on a
fresh service: without the dashboard (``--baseline-seconds``), with it and one reader of its
server-sent events (what a browser receives; ``--seconds``), and without it again. Reported:

- the service's latency inside itself (frame arrival to action event, p50 and p99 of its status)
  in each phase, the ratio of with to without, and the two phases without against each other
  (``latency_noise``): the dashboard must cost the service nothing beyond that noise
  (``latency_ratio_with_to_worse_without`` at most about 1), and the service's CPU share;
- the dashboard's CPU share;
- the updates the reader received per second, and per visible performer (each update carries
  every visible performer): at least 5 per second is the target;
- the dashboard's resident memory over the phase (start, peak, end): under 300 MB is the target.

A generator that fell behind its schedule (``generators_fell_behind``) means the service did
not sustain the load, and the latencies then say so rather than anything of the dashboard.
With ``--batch`` the frames come as a capture stage sends them, one batch per tick: the
service sustains more performers so (docs/decisions/2026-12-measured-figures.md).

    python -m bench dashboard [--seconds 600] [--performers 50] [--batch] [--json]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path

from bench import harness
from bench.common import single_thread

single_thread()

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from bench.loadgen import run_load  # noqa: E402
from bench.soak import Service, cpu_seconds, free_port, rss_mb, status  # noqa: E402
from primitives.data.synthetic import default_training_set, perform  # noqa: E402
from primitives.segment.resampling import resample  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from service.schemas import layout_id  # noqa: E402
from service.zconfig import zenoh_config  # noqa: E402


class Reader:
    """A browser's side of ``/api/events``: counts the updates and the performers in each."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.updates = 0
        self.performers: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)

    def start(self) -> Reader:
        self._thread.start()
        return self

    def _read(self) -> None:
        with urllib.request.urlopen(self.url, timeout=30) as stream:
            for line in stream:
                if self._stop.is_set():
                    return
                if line.startswith(b"data: "):
                    self.updates += 1
                    self.performers.append(len(json.loads(line[6:])["performers"]))

    def stop(self) -> None:
        self._stop.set()


def _phase(
    endpoint: str, values: np.ndarray, lid: str, names: list[str], seconds: float, batch: bool, service: int
) -> dict[str, object]:
    began, cpu = time.monotonic(), cpu_seconds(service)
    load = run_load(endpoint, values, lid, names, seconds, batch=batch)
    elapsed, cpu = time.monotonic() - began, cpu_seconds(service) - cpu
    with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
        s, _ = status(session)
    return {
        "seconds": round(elapsed, 1),
        "service_cpu_share": round(cpu / elapsed, 3),
        "latency_ms": s.latency_ms.get("action"),
        "frames_sent": load.frames,
        "frames_accepted": s.frames,
        "rejected": dict(s.rejected),
        "generator_lag_p99_ms": round(1000 * load.lag_p99, 2),
        "generators_fell_behind": load.fell_behind,
    }


def _dashboard(endpoint: str, port: int) -> subprocess.Popen[bytes]:
    command = [
        sys.executable,
        "-m",
        "primitives.cli",
        "dashboard",
        "--connect",
        endpoint,
        "--http",
        f"127.0.0.1:{port}",
    ]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _sample_rss(pid: int, stop: threading.Event, out: list[float]) -> None:
    while not stop.wait(1.0):
        try:
            out.append(rss_mb(pid))
        except (OSError, RuntimeError):
            return


def _with_dashboard(
    endpoint: str,
    port: int,
    values: np.ndarray,
    lid: str,
    names: list[str],
    seconds: float,
    batch: bool,
    service: int,
) -> dict[str, object]:
    """The phase with the dashboard process subscribed and one reader of its event stream."""
    dashboard = _dashboard(endpoint, port)
    try:
        url = f"http://127.0.0.1:{port}/"
        for _ in range(100):
            try:
                urllib.request.urlopen(url + "api/state", timeout=2).read()
                break
            except OSError:
                time.sleep(0.2)
        rss: list[float] = [rss_mb(dashboard.pid)]
        stop = threading.Event()
        sampler = threading.Thread(target=_sample_rss, args=(dashboard.pid, stop, rss), daemon=True)
        sampler.start()
        reader = Reader(url + "api/events").start()
        began, cpu = time.monotonic(), cpu_seconds(dashboard.pid)
        phase = _phase(endpoint, values, lid, names, seconds, batch, service)
        elapsed, cpu = time.monotonic() - began, cpu_seconds(dashboard.pid) - cpu
        reader.stop()
        stop.set()
        sampler.join(5)
    finally:
        dashboard.terminate()
        dashboard.wait(30)
    shown = float(np.median(reader.performers)) if reader.performers else 0.0
    rate = round(reader.updates / elapsed, 2)
    return {
        "with_dashboard": phase,
        "dashboard": {
            "updates_per_s": rate,
            "cpu_share": round(cpu / elapsed, 3),
            "performers_shown_median": shown,
            # Every update carries every visible performer.
            "updates_per_s_per_visible_performer": rate if shown else 0.0,
            "rss_mb": {"start": round(rss[0], 1), "peak": round(max(rss), 1), "end": round(rss[-1], 1)},
        },
    }


def _served(path: Path, flags: tuple[str, ...], run: Callable[[str, int], dict[str, object]]) -> dict[str, object]:
    """``run(endpoint, service_pid)`` beside a fresh ``primitives serve`` of the vocabulary at ``path``."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = Service(path, endpoint, *flags)
    try:
        with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
            status(session)
        return run(endpoint, service.process.pid)
    finally:
        service.stop()


def _ratios(report: dict[str, object]) -> dict[str, object]:
    """The service's latency with the dashboard over without (before), and the two without over each other."""

    def latency(name: str) -> dict[str, float]:
        phase = report.get(name)
        return (phase.get("latency_ms") or {}) if isinstance(phase, dict) else {}

    before, with_, after = latency("without_dashboard"), latency("with_dashboard"), latency("without_dashboard_after")
    out: dict[str, object] = {}
    if before and with_:
        out["latency_ratio_with_to_without"] = {
            k: round(with_[k] / before[k], 3) for k in ("p50", "p99") if before.get(k)
        }
        if after:
            # With against the worse of the two phases without: within noise when at most 1.
            out["latency_ratio_with_to_worse_without"] = {
                k: round(with_[k] / max(before[k], after[k]), 3) for k in ("p50", "p99") if before.get(k)
            }
    if before and after:
        out["latency_noise"] = {k: round(after[k] / before[k], 3) for k in ("p50", "p99") if before.get(k)}
    return out


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--seconds", type=float, default=600.0, help="length of each phase (default 600)")
    parser.add_argument("--performers", type=int, default=50, help="performers streaming at 120 Hz (default 50)")
    parser.add_argument(
        "--baseline-seconds",
        type=float,
        default=None,
        help="length of the phase without the dashboard (default: --seconds)",
    )
    parser.add_argument(
        "--batch",
        action="store_true",
        help="the performers' frames as one batch per tick (a capture stage), not one message per frame",
    )
    args = harness.parse(parser)
    motions, ranges = default_training_set()
    vocab = train(motions, ranges)
    path = vocab.save(Path(tempfile.mkdtemp(prefix="dashboard-bench-")) / "v.vocab")
    test = perform(seed=70).motion
    values = resample(test.values, test.n_frames * 2)
    lid, names = layout_id(list(vocab.channels)), [f"p{i}" for i in range(args.performers)]
    report: dict[str, object] = {
        "performers": args.performers,
        "seconds": args.seconds,
        "messages": "batches" if args.batch else "one per frame",
    }
    flags = ("--max-performers", str(args.performers + 10))
    baseline = args.baseline_seconds if args.baseline_seconds is not None else args.seconds
    load = (values, lid, names)
    # Each phase its own fresh service, so that its status latency is that phase's alone; a
    # phase without the dashboard before and after the one with it, so that the two without
    # say what the noise is.
    report["without_dashboard"] = _served(path, flags, lambda e, pid: _phase(e, *load, baseline, args.batch, pid))
    port = free_port()
    report |= _served(path, flags, lambda e, pid: _with_dashboard(e, port, *load, args.seconds, args.batch, pid))
    report["without_dashboard_after"] = _served(path, flags, lambda e, pid: _phase(e, *load, baseline, args.batch, pid))
    report |= _ratios(report)
    for name in ("without_dashboard", "with_dashboard", "without_dashboard_after", "dashboard"):
        print(f"{name}: {report.get(name)}")
    print(f"with / without: {report.get('latency_ratio_with_to_without')}; noise: {report.get('latency_noise')}")
    harness.finish(args, report)


if __name__ == "__main__":
    main()
