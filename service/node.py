"""The streaming service's transport on Zenoh: subscribe to frames, hand them to ingest, publish.

Callbacks only enqueue (a bounded queue; a full queue counts the frame as ``overload``); one
worker thread passes each payload to :class:`~service.ingest.Ingest`, which validates, maps,
orders, recognizes and counts every rejection, and publishes what comes out: error reports on
the error key, then action events, the imitation command and behavior events. Events use
``CongestionControl.BLOCK`` (none may be lost); imitation commands use ``DROP`` with real-time
priority, since a stale command is worse than a missing one.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import zlib
from collections import Counter, deque
from collections.abc import Sequence
from typing import Any

import numpy as np
import zenoh
from pydantic import BaseModel

from primitives.vocab.vocabulary import Vocabulary
from service import keys
from service.codec import encode, parse
from service.ingest import Ingest
from service.schemas import Frame, ImitationCommand, Status, layout_id
from service.settings import ServiceSettings
from service.zconfig import config_of

__all__ = ["ServiceNode", "layout_id"]

log = logging.getLogger("primitives.service")
_STOP = object()


class ServiceNode:
    """A running service instance.

    Parameters
    ----------
    vocab : Vocabulary
    settings : ServiceSettings
    vocab_name : str
        Shown in the status.
    """

    def __init__(self, vocab: Vocabulary, settings: ServiceSettings, vocab_name: str = "") -> None:
        self.vocab = vocab
        self.settings = settings
        self.vocab_name = vocab_name
        self.pipeline_settings = settings.pipeline()
        self.ingest = Ingest(vocab, self.pipeline_settings)
        self.published = Counter[str]()
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=settings.queue)
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._overload = 0
        self._session: zenoh.Session | None = None
        self._declared: list[Any] = []
        self._worker: threading.Thread | None = None
        self._started = time.monotonic()
        self._last_arrival = 0.0
        self._pending: dict[str, bool] = {}
        # Seconds from a frame's arrival to the publication of its events, the most recent ones.
        self._latency: dict[str, deque[float]] = {"action": deque(maxlen=2048), "command": deque(maxlen=2048)}
        self._received = 0
        shard = settings.shard.split("/") if settings.shard else None
        self._shard = (int(shard[0]), int(shard[1])) if shard else None

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> ServiceNode:
        """Warm up, open the session and declare everything."""
        s = self.settings
        self._warm_up()
        self._session = zenoh.open(config_of(s.zenoh()))
        self._declared.append(self._session.declare_subscriber(keys.frames(s.prefix, s.performers), self._on_frame))
        self._declared.append(self._session.declare_queryable(keys.status(s.prefix, s.instance), self._on_status))
        self._publisher(keys.errors(s.prefix), command=False)
        if s.commands:
            self._publisher(keys.commands(s.prefix, s.robot), command=True)
        self._worker = threading.Thread(target=self._run, name=f"{s.instance}-worker", daemon=True)
        self._worker.start()
        log.info("service %s serving %s on %s", s.instance, self.vocab_name, keys.frames(s.prefix, s.performers))
        return self

    def _warm_up(self) -> None:
        # One training instance through a throwaway ingest, encoded like live input and its
        # outputs encoded like live output: the first real performer then finds every code path
        # loaded and every lazy structure built (its first event otherwise took several times
        # as long).
        primitive = next(iter(self.vocab.primitives.values()), None)
        n = self.vocab.manifest.window_frames + 1
        rows = primitive.instances[0] if primitive is not None else np.zeros((n, len(self.vocab.channels)))
        ingest = Ingest(self.vocab, self.pipeline_settings)
        fps, layout = self.vocab.manifest.fps, ingest.layouts.own
        for i, row in enumerate(rows):
            got = ingest.push(
                "warm-up", encode(Frame(performer="warm-up", seq=i, t=i / fps, values=row.tolist(), layout=layout))
            )
            command = got.pipeline.take_command() if got.pipeline is not None else None
            for message in [*got.actions, *got.others, *got.errors, *([command] if command is not None else [])]:
                parse(encode(message))
        # Each primitive's interpolant is fitted on first use: a unit's first command paid for it
        # (up to 3.7 ms in the service's trace).
        self.vocab.runtime.warm()

    def stop(self) -> None:
        """Finish queued frames, close open actions, undeclare and close the session."""
        if self._worker is not None:
            self._queue.put(_STOP)
            self._worker.join(timeout=30)
            self._worker = None
        for item in self._declared:
            try:
                item.undeclare()
            except Exception:
                log.debug("undeclare failed", exc_info=True)
        self._declared.clear()
        for pub in self._publishers.values():
            try:
                pub.undeclare()
            except Exception:
                log.debug("undeclare failed", exc_info=True)
        self._publishers.clear()
        if self._session is not None:
            self._session.close()
            self._session = None

    def __enter__(self) -> ServiceNode:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def wait_idle(self, timeout: float = 10.0, quiet: float = 0.2, received: int | None = None) -> bool:
        """Block until the frames sent have been processed.

        Parameters
        ----------
        timeout : float
            Seconds to wait at most.
        quiet : float
            Seconds with no arrival, counted from the last arrival or from this call,
            whichever is later; covers frames published but not yet delivered.
        received : int, optional
            Samples (accepted or rejected) that must have arrived on the frame keys first.

        Returns
        -------
        bool
            False when ``timeout`` passed first.
        """
        called = time.monotonic()
        deadline = called + timeout
        while time.monotonic() < deadline:
            arrived = received is None or self._received >= received
            since = time.monotonic() - max(self._last_arrival, called)
            if arrived and self._queue.unfinished_tasks == 0 and since >= quiet:
                return True
            time.sleep(0.005)
        return False

    # -- input --------------------------------------------------------------------------
    def owns(self, performer: str) -> bool:
        """Whether this instance serves ``performer`` (its shard, when sharded)."""
        if self._shard is None:
            return True
        index, count = self._shard
        return zlib.crc32(performer.encode()) % count == index

    def _on_frame(self, sample: zenoh.Sample) -> None:
        # Zenoh's thread: only enqueue.
        self._last_arrival = time.monotonic()
        self._received += 1
        try:
            self._queue.put_nowait((str(sample.key_expr), sample.payload.to_bytes(), time.perf_counter()))
        except queue.Full:
            self._overload += 1  # an int of its own: the worker's tables are not touched here

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is _STOP:
                    self._flush_all()
                    return
                self._handle(*item)
            except Exception:
                log.exception("unexpected error while processing a frame")
                with self.ingest.lock:
                    self.ingest.rejected["internal"] += 1
            finally:
                self._queue.task_done()

    def _handle(self, key: str, payload: bytes, received: float) -> None:
        performer = keys.performer_of(key, self.settings.prefix)
        if performer is None or not self.owns(performer):
            return
        got = self.ingest.push(performer, payload)
        for report in got.errors:
            self._publish(keys.errors(self.settings.prefix), report)
        if got.pipeline is None:
            return
        # Action events first, then the robot's command, then behavior progress: the command
        # does not wait for the behavior events' publication.
        self._emit(performer, got.actions)
        if got.actions:
            self._latency["action"].append(time.perf_counter() - received)
        command = got.pipeline.take_command()
        if command is not None:
            self._publish(keys.commands(self.settings.prefix, self.settings.robot), command)
            self._latency["command"].append(time.perf_counter() - received)
        self._emit(performer, got.others)
        self._declare_pending()

    # -- output -------------------------------------------------------------------------
    @staticmethod
    def _qos(command: bool) -> dict[str, Any]:
        # Commands: the newest target matters, so drop under congestion, at the highest priority.
        # Events: every one counts, so block.
        if command:
            return {"congestion_control": zenoh.CongestionControl.DROP, "priority": zenoh.Priority.REAL_TIME}
        return {"congestion_control": zenoh.CongestionControl.BLOCK, "priority": zenoh.Priority.DATA_HIGH}

    def _publisher(self, key: str, command: bool) -> zenoh.Publisher:
        pub = self._publishers.get(key)
        if pub is None:
            assert self._session is not None
            pub = self._publishers[key] = self._session.declare_publisher(key, **self._qos(command))
        return pub

    def _publish(self, key: str, message: BaseModel) -> None:
        if self._session is None:
            return
        command = isinstance(message, ImitationCommand)
        pub = self._publishers.get(key)
        if pub is not None:
            pub.put(encode(message))
        else:
            # A key's first message goes out at once with the same QoS; its publisher is
            # declared after the frame (a new performer's first event took ~1 ms longer
            # when the declaration came first).
            self._session.put(key, encode(message), **self._qos(command))
            self._pending[key] = command
        self.published[getattr(message, "kind", "")] += 1

    def _declare_pending(self) -> None:
        while self._pending:
            key, command = self._pending.popitem()
            self._publisher(key, command)

    def _emit(self, performer: str, outputs: Sequence[BaseModel]) -> None:
        prefix = self.settings.prefix
        for message in outputs:
            kind = getattr(message, "kind", "")
            if kind == "action":
                self._publish(keys.actions(prefix, performer), message)
            elif kind == "behavior":
                self._publish(keys.behaviors(prefix, performer), message)

    def _flush_all(self) -> None:
        for performer, events in self.ingest.flush().items():
            self._emit(performer, events)

    # -- status -------------------------------------------------------------------------
    def status(self) -> Status:
        """Counters now."""
        frames, rejected = self.ingest.totals()
        if self._overload:
            rejected["overload"] = rejected.get("overload", 0) + self._overload
        return Status(
            instance=self.settings.instance,
            uptime_s=time.monotonic() - self._started,
            frames=frames,
            rejected=rejected,
            performers=self.ingest.performer_counts(),
            vocabulary=self.vocab_name,
            latency_ms={kind: _summary(list(times)) for kind, times in list(self._latency.items()) if times},
        )

    def _on_status(self, query: zenoh.Query) -> None:
        query.reply(keys.status(self.settings.prefix, self.settings.instance), encode(self.status()))


def _summary(seconds: list[float]) -> dict[str, float]:
    ms = np.asarray(seconds) * 1000.0
    p50, p99 = np.percentile(ms, [50, 99])
    return {"p50": round(float(p50), 3), "p99": round(float(p99), 3), "max": round(float(ms.max()), 3), "n": len(ms)}
