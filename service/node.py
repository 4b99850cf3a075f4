"""The streaming service's transport on Zenoh: subscribe to frames, hand them to ingest, publish.

Callbacks check what costs nothing to check (the key's performer id, the payload's size) and
put the payload in its performer's lane of a :class:`~service.scheduler.FairQueue`, which
bounds the live performers, the rate new ones are admitted at, and the frames and bytes that
wait; whatever it refuses is counted by reason (``capacity``, ``rate``, ``overload``) and
reported on the error key once a second, summed. One worker thread takes the lanes round robin,
a round of up to ``round_frames`` performers' frames at a time, and passes each payload to
:class:`~service.ingest.Ingest`, which validates, maps, orders, recognizes and counts every
rejection; the decisions due in a round are made together (one feature evaluation, one stack
of products, one distance computation). The worker publishes what comes out, frame by frame:
error reports on the error key, then action events, the imitation command and behavior events. Events use
``CongestionControl.BLOCK`` (none may be lost); imitation commands use ``DROP`` with real-time
priority, since a stale command is worse than a missing one.

A performer silent for ``idle_seconds`` is evicted: its open action and behavior are ended
(the events published), its publishers undeclared and its counts folded into the totals; one
whose frames were all refused, after one second. At
shutdown the worker finishes the queued frames for up to ``drain_seconds``, then drops the
rest (counted as ``shutdown``), ends every open action, and the final counters are logged.
"""

from __future__ import annotations

import logging
import re
import threading
import time
import zlib
from collections import Counter, deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import zenoh
from pydantic import BaseModel

from primitives.data.io.ros2 import encode_joint_state, joint_name, joint_positions, read_joint_map
from primitives.errors import SettingsError
from primitives.vocab.vocabulary import Vocabulary
from service import keys
from service.codec import MAX_BATCH_PAYLOAD, MAX_PAYLOAD, CodecError, encode, parse, split_batch
from service.ingest import Accepted, Ingest
from service.rehearsal import DecisionClock, Rehearsal, instance_rows
from service.ros2 import JointMap
from service.scheduler import FairQueue, Waiting
from service.schemas import PERFORMER_ID, ErrorReport, Frame, ImitationCommand, Status, layout_id
from service.settings import ServiceSettings
from service.zconfig import config_of, open_session

__all__ = ["ServiceNode", "layout_id"]

log = logging.getLogger("primitives.service")
_PERFORMER_ID = re.compile(PERFORMER_ID)
#: Seconds between the worker's housekeeping rounds (idle eviction) and between the summed
#: reports of early refusals.
_HOUSEKEEPING = 0.1
_REPORTS = 1.0
#: Performers evicted per housekeeping round at most: evictions publish events and undeclare
#: publishers, and a thousand at once held the worker for seconds. Beyond the first, a round
#: stops once it has taken ``_EVICTING`` seconds while an established performer's frames wait.
_EVICTIONS = 20
_EVICTING = 0.002
#: Messages a key carries by ``session.put`` before the node declares a publisher for it.
_DECLARE_AFTER = 3
#: A performer whose frames were all refused is forgotten after this many seconds of silence.
_REFUSED_IDLE = 1.0
#: Seconds without an arrival after which a stopping service takes the frames in flight to have come.
_QUIET = 0.25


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
        renames = read_joint_map(settings.ros2_joint_map) if settings.ros2_joint_map is not None else None
        per_performer = settings.max_layouts_per_performer
        joints = JointMap(vocab.channels, renames, settings.max_layouts, per_performer)
        self.ingest = Ingest(
            vocab,
            self.pipeline_settings,
            settings.max_layouts,
            settings.max_performers,
            joints,
            settings.ros2_seq,
            layouts_per_performer=per_performer,
            idle_seconds=settings.idle_seconds,
        )
        self.published = Counter[str]()
        self._queue = FairQueue(
            max_lanes=settings.max_performers,
            lane_items=settings.performer_queue,
            max_items=settings.queue,
            max_bytes=settings.queue_bytes,
            lane_bytes=min(settings.performer_queue_bytes, settings.queue_bytes),
            new_per_second=settings.new_performers_per_s,
            new_burst=max(1.0, settings.new_performers_per_s),
        )
        self._publishers: dict[str, zenoh.Publisher] = {}
        # Refusals on Zenoh's threads, before the worker: counted here (under their own lock),
        # added to the totals in the status and reported, summed, by the worker.
        self._refused = Counter[str]()
        self._unreported = Counter[str]()
        self._refused_lock = threading.Lock()
        self._stopping = threading.Event()
        self._session: zenoh.Session | None = None
        self._declared: list[Any] = []
        self._worker: threading.Thread | None = None
        self._started = time.monotonic()
        self._last_arrival = 0.0
        self._pending: dict[str, bool] = {}
        self._undeclared_puts: Counter[str] = Counter()
        # Seconds from a frame's arrival to the publication of its events, the most recent ones.
        self._latency: dict[str, deque[float]] = {"action": deque(maxlen=2048), "command": deque(maxlen=2048)}
        self._received = 0
        self._own_frames: zenoh.KeyExpr | None = None
        shard = settings.shard.split("/") if settings.shard else None
        self._shard = (int(shard[0]), int(shard[1])) if shard else None
        try:
            self._imitate = zenoh.KeyExpr(settings.imitate)
        except zenoh.ZError as error:
            raise SettingsError(f"imitate must be a key-expression chunk, got {settings.imitate!r} ({error})") from None
        self._imitated: dict[str, bool] = {}
        self._robot_listening = False
        # When live decision frames are due, for the rehearsals of an idle worker (service.rehearsal).
        self._clock = DecisionClock(settings.rehearse_seconds) if settings.rehearse_seconds > 0 else None
        self._rehearsal: Rehearsal | None = None

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> ServiceNode:
        """Warm up, open the session and declare everything."""
        s = self.settings
        self._warm_up()
        self._session = open_session(config_of(s.zenoh()))
        frames = keys.frames(s.prefix, s.performers)
        self._declared.append(self._session.declare_subscriber(frames, _on_network_thread(self._on_frame)))
        batches = _on_network_thread(self._on_batch)
        self._declared.append(self._session.declare_subscriber(keys.frame_batches(s.prefix), batches))
        self._declared.append(self._session.declare_queryable(keys.status(s.prefix, s.instance), self._on_status))
        if s.ros2_joint_states:
            joint_states = _on_network_thread(self._on_joint_state)
            self._declared.append(self._session.declare_subscriber(s.ros2_joint_states, joint_states))
            log.info("service %s takes ROS 2 JointState frames on %s", s.instance, s.ros2_joint_states)
        self._publisher(keys.errors(s.prefix), command=False)
        if s.commands:
            commands = self._publisher(keys.commands(s.prefix, s.robot), command=True)
            # A command is built only while a robot subscribes to them: the commands were a
            # quarter to a third of the worker's time (bench/service_bench.py), for no one.
            # The stubs say bool; zenoh-python 1.x returns a status whose ``matching`` tells.
            self._robot_listening = bool(commands.matching_status.matching)  # type: ignore[attr-defined]
            self._declared.append(commands.declare_matching_listener(self._on_matching))
        self._worker = threading.Thread(target=self._run, name=f"{s.instance}-worker", daemon=True)
        self._worker.start()
        log.info(
            "service %s serving %s on %s and %s",
            s.instance,
            self.vocab_name,
            keys.frames(s.prefix, s.performers),
            keys.frame_batches(s.prefix),
        )
        return self

    def _warm_up(self) -> None:
        # One training instance through a throwaway ingest, encoded like live input and its
        # outputs encoded like live output: the first real performer then finds every code path
        # loaded and every lazy structure built (its first event otherwise took several times
        # as long).
        ingest = Ingest(self.vocab, self.pipeline_settings)
        # Long enough for a full window and the filter's steady step, with decisions after
        # both: each takes compiled kernels that would otherwise load on a live performer's
        # frame (a first event took 7-12 ms loading the filter's and the projection's).
        rows = instance_rows(self.vocab, self.pipeline_settings, 2)
        fps, layout = self.vocab.manifest.fps, ingest.layouts.own
        # With a JointState subscriber, every other frame comes as CDR (building the decoder
        # took a first JointState 0.1-0.3 s).
        cdr = self.settings.ros2_joint_states is not None
        names = [joint_name(c) for c in self.vocab.channels]
        for i, row in enumerate(rows):
            if cdr and i % 2:
                cdr_payload = encode_joint_state(names, joint_positions(self.vocab.channels, row), i / fps)
                got = ingest.push_joint_state("warm-up", cdr_payload, defer=True)
            else:
                frame = Frame(performer="warm-up", seq=i, t=i / fps, values=row.tolist(), layout=layout)
                got = ingest.push("warm-up", encode(frame), defer=True)
            ingest.settle([got])  # as the worker's rounds do
            command = got.pipeline.take_command() if got.pipeline is not None else None
            for message in [*got.actions, *got.others, *got.errors, *([command] if command is not None else [])]:
                parse(encode(message))
        # Each primitive's interpolant is fitted on first use: a unit's first command paid for it
        # (up to 3.7 ms in the service's trace).
        self.vocab.runtime.warm()
        if self._clock is not None:
            self._rehearsal = Rehearsal(self.vocab, self.pipeline_settings, layout)
            self._rehearsal.run()

    def stop(self) -> None:
        """Stop admitting frames, finish the queued ones (``drain_seconds`` at most, the rest dropped
        and counted as ``shutdown``), end open actions, undeclare and close the session.

        Every frame that arrives counts: the subscribers stay declared until the frames in flight
        have arrived (no arrival for ``_QUIET`` seconds since the stop began or the last arrival,
        ``drain_seconds`` at most), each refused as ``shutdown``, so that ``frames`` and
        ``rejected`` add up to what was received. Frames put just before the stop may not have
        begun to arrive when it begins (on a loaded machine): they too get ``_QUIET`` seconds.
        """
        self._queue.close()
        self._stopping.set()
        began = time.monotonic()
        deadline = began + self.settings.drain_seconds
        while time.monotonic() < deadline and time.monotonic() - max(self._last_arrival, began) < _QUIET:
            time.sleep(_QUIET / 5)
        for item in self._declared:
            try:
                item.undeclare()
            except Exception:
                log.debug("undeclare failed", exc_info=True)
        self._declared.clear()
        if self._worker is not None:
            self._worker.join(timeout=self.settings.drain_seconds + 30.0)
            if self._worker.is_alive():
                # Still inside one frame: the session stays open for it (closing it under a
                # running publisher aborts the process).
                log.error("worker still busy after stop; the session stays open")
                return
            self._worker = None
        for pub in list(self._publishers.values()):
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
            if arrived and self._queue.pending == 0 and since >= quiet:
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
        self._admit(sample, keys.performer_of(str(sample.key_expr), self.settings.prefix), joint_state=False)

    def _on_batch(self, sample: zenoh.Sample) -> None:
        # Zenoh's thread: the batch's envelope only; each frame then queues as if it had come
        # on its performer's key (the per-message cost of the transport is paid once).
        self._last_arrival = time.monotonic()
        try:
            if len(sample.payload) > MAX_BATCH_PAYLOAD:
                # Refused before it is copied, like a frame over MAX_PAYLOAD.
                raise CodecError("too_large", f"batch of {len(sample.payload)} bytes")
            frames = split_batch(sample.payload.to_bytes())
        except CodecError as error:
            self._received += 1
            self._refuse(error.reason)
            return
        received = time.perf_counter()
        # Each frame stays decoded (validated by the worker like a frame of its own); it counts
        # for its share of the batch's bytes in the queue's bounds.
        share = max(1, len(sample.payload) // len(frames))
        for performer, frame in frames:
            self._received += 1
            if performer is None or not _PERFORMER_ID.match(performer):
                # As on a frame key: a bad id is its shard's to count (no id: every shard's).
                if performer is None or self.owns(performer):
                    self._refuse("schema")
            elif self._takes(performer):
                self._enqueue(Waiting(performer, b"", received, decoded=frame, share=share))

    def _takes(self, performer: str) -> bool:
        """Whether a valid performer's frames from a batch are this instance's: its shard, and
        its ``performers`` key chunk."""
        if not self.owns(performer):
            return False
        if self.settings.performers == "*":
            return True
        if self._own_frames is None:
            self._own_frames = zenoh.KeyExpr(keys.frames(self.settings.prefix, self.settings.performers))
        return bool(self._own_frames.intersects(zenoh.KeyExpr(keys.frames(self.settings.prefix, performer))))

    def _on_joint_state(self, sample: zenoh.Sample) -> None:
        # A ROS 2 JointState (CDR), for the configured performer or the one its key names.
        self._admit(sample, self._ros2_performer(str(sample.key_expr)), joint_state=True)

    def _admit(self, sample: zenoh.Sample, performer: str | None, joint_state: bool) -> None:
        # Zenoh's thread: checks that cost nothing, then the performer's lane; no worker table
        # is touched here.
        self._last_arrival = time.monotonic()
        self._received += 1
        if performer is None or not self.owns(performer):
            return
        if not _PERFORMER_ID.match(performer):
            self._refuse("schema")
            return
        if len(sample.payload) > MAX_PAYLOAD:
            # Refused before it is copied or queued: big payloads cannot pile up behind the worker.
            self._refuse("too_large")
            return
        attachment = sample.attachment.to_bytes() if joint_state and sample.attachment is not None else None
        self._enqueue(Waiting(performer, sample.payload.to_bytes(), time.perf_counter(), joint_state, attachment))

    def _enqueue(self, waiting: Waiting) -> None:
        """Into the performer's lane, or counted as refused (overload, capacity, rate, shutdown)."""
        verdict = self._queue.put(waiting)
        if verdict != "ok":
            self._refuse("shutdown" if verdict == "closed" else verdict)

    def _ros2_performer(self, key: str) -> str | None:
        """The performer of a JointState key: the configured id, or the key's chunk it names."""
        setting = self.settings.ros2_performer
        if not setting.startswith("key:"):
            return setting
        chunks = key.split("/")
        index = int(setting[4:])
        return chunks[index] if index < len(chunks) else None

    def _refuse(self, reason: str) -> None:
        with self._refused_lock:
            self._refused[reason] += 1
            self._unreported[reason] += 1

    def _run(self) -> None:
        next_housekeeping = time.monotonic() + _HOUSEKEEPING
        next_report = time.monotonic() + _REPORTS
        drain_until: float | None = None
        while True:
            if self._stopping.is_set() and drain_until is None:
                drain_until = time.monotonic() + self.settings.drain_seconds
            if drain_until is not None and time.monotonic() > drain_until:
                dropped = self._queue.drop_all()
                if dropped:
                    log.warning("shutdown: %d queued frame(s) dropped", dropped)
                    with self._refused_lock:
                        self._refused["shutdown"] += dropped
            wait = 0.2
            if self._clock is not None and self._queue.pending == 0:
                # Read only when the worker would block: it looks at every performer.
                wait = self._clock.wait(time.perf_counter())
            items = self._queue.get_round(self.settings.round_frames, timeout=wait)
            if not items:
                if self._stopping.is_set():
                    self._guarded(self._flush_all)
                    self._guarded(self._report_refused)
                    return
                self._guarded(self._rehearse)
            else:
                began = time.perf_counter()
                try:
                    self._handle_round(items)
                finally:
                    ended = time.perf_counter()
                    self._queue.done(ended - began)
                    if self._clock is not None:
                        self._clock.worked(ended)
            if time.monotonic() >= next_housekeeping:
                next_housekeeping = time.monotonic() + _HOUSEKEEPING
                self._guarded(self._housekeeping)
            if time.monotonic() >= next_report:
                next_report = time.monotonic() + _REPORTS
                self._guarded(self._report_refused)

    def _rehearse(self) -> None:
        """With nothing waiting: one decision on the throwaway performer, when the clock says a
        live decision frame is due within ``rehearse_seconds`` (:class:`~service.rehearsal.DecisionClock`)."""
        if self._clock is None or self._rehearsal is None or not self._clock.take(time.perf_counter()):
            return
        began = time.perf_counter()
        self._rehearsal.run(lambda: self._queue.pending > 0)
        self._queue.charge(time.perf_counter() - began)

    def _guarded(self, work: Any, *args: Any) -> Any:
        """``work(*args)``, or None when it raised (logged and counted as ``internal``)."""
        try:
            return work(*args)
        except Exception:
            log.exception("unexpected error in the service's worker")
            with self.ingest.lock:
                self.ingest.rejected["internal"] += 1
            return None

    def _housekeeping(self) -> None:
        now = time.monotonic()
        began = time.perf_counter()
        # A performer whose frames were all refused holds its place only while it sends: after
        # a second of silence its lane and its counts go (the totals keep them). A few per
        # round, so that evictions never hold the worker for long, and their time is charged
        # to the new performers' share of the worker.
        candidates = [p for p in self.ingest.idle(now, _REFUSED_IDLE) if not self.ingest.has_pipeline(p)]
        if self.settings.idle_seconds > 0:
            candidates += self.ingest.idle(now, self.settings.idle_seconds)
        for n, performer in enumerate(list(dict.fromkeys(candidates))[:_EVICTIONS]):
            if n and time.perf_counter() - began > _EVICTING and self._queue.established_waiting:
                break
            self._evict(performer)
        self._queue.charge(time.perf_counter() - began)

    def _evict(self, performer: str) -> None:
        # Only a lane with nothing waiting is closed; a frame that arrives after opens a new one.
        if not self._queue.release(performer):
            return
        self._imitated.pop(performer, None)
        if self._clock is not None:
            self._clock.forget(performer)
        self._emit(performer, self.ingest.evict(performer))
        prefix = self.settings.prefix
        for key in (keys.actions(prefix, performer), keys.behaviors(prefix, performer)):
            pub = self._publishers.pop(key, None)
            self._pending.pop(key, None)
            self._undeclared_puts.pop(key, None)
            if pub is not None:
                try:
                    pub.undeclare()
                except Exception:
                    log.debug("undeclare failed", exc_info=True)

    def _report_refused(self) -> None:
        with self._refused_lock:
            unreported = dict(self._unreported)
            self._unreported.clear()
        for reason, count in unreported.items():
            detail = {
                "capacity": f"{count} frame(s) of new performers refused: {self.settings.max_performers} live",
                "rate": f"{count} frame(s) of new performers refused: over {self.settings.new_performers_per_s:g}/s",
                "overload": f"{count} frame(s) dropped: the service's queue is full",
                "too_large": f"{count} payload(s) over {MAX_PAYLOAD} bytes (a frame) or {MAX_BATCH_PAYLOAD} "
                "(a frame batch) refused",
                "schema": f"{count} frame(s) on keys whose performer id is not 1-64 of [A-Za-z0-9_.-], or frame "
                "batches (or frames of them) that name none",
                "malformed": f"{count} frame batch(es) that are not msgpack",
                "shutdown": f"{count} frame(s) dropped at shutdown",
            }.get(reason, f"{count} frame(s) refused")
            report = ErrorReport(performer=None, reason=reason, detail=detail, count=count)  # type: ignore[arg-type]
            self._publish(keys.errors(self.settings.prefix), report)

    def _handle_round(self, items: list[Waiting]) -> None:
        """A round of frames, each of another performer: each taken in, the decisions due
        made together, then each frame's reports and events published in turn."""
        taken = [(item, self._guarded(self._take, item)) for item in items]
        accepted = [got for _, got in taken if got is not None]
        # Should this fail, the decisions stay due and the performers' next frames make them.
        self._guarded(self.ingest.settle, accepted)
        for item, got in taken:
            if got is not None:
                self._guarded(self._handle, item, got)

    def _take(self, item: Waiting) -> Accepted:
        if item.joint_state:
            return self.ingest.push_joint_state(item.performer, item.payload, item.attachment, defer=True)
        return self.ingest.push(item.performer, item.payload, defer=True, decoded=item.decoded)

    def _handle(self, item: Waiting, got: Accepted) -> None:
        performer = item.performer
        received = item.received
        for report in got.errors:
            self._publish(keys.errors(self.settings.prefix), report)
        if got.pipeline is None:
            return
        if self._clock is not None:
            self._clock.saw(performer, received, got.pipeline.frames_to_decision)
        # Action events first, then the robot's command, then behavior progress: the command
        # does not wait for the behavior events' publication.
        self._emit(performer, got.actions)
        if got.actions:
            self._latency["action"].append(time.perf_counter() - received)
        if self._robot_listening and self._imitates(performer):
            command = got.pipeline.take_command()
            if command is not None:
                self._publish(keys.commands(self.settings.prefix, self.settings.robot), command)
                self._latency["command"].append(time.perf_counter() - received)
        else:
            got.pipeline.drop_command()
        self._emit(performer, got.others)
        self._declare_pending()

    @property
    def robot_listening(self) -> bool:
        """Whether a subscriber of the robot's commands exists (commands are built only then)."""
        return self._robot_listening

    def _imitates(self, performer: str) -> bool:
        """Whether ``performer`` matches ``imitate`` (remembered while the performer is live)."""
        known = self._imitated.get(performer)
        if known is None:
            known = self._imitated[performer] = self._imitate.intersects(zenoh.KeyExpr(performer))
        return known

    def _on_matching(self, status: Any) -> None:
        self._robot_listening = bool(status.matching)
        log.info("imitation commands: %s", "a robot subscribes" if status.matching else "no robot subscribes")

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
            # A key's first messages go out at once with the same QoS; its publisher is
            # declared after the frame that sent its third (a new performer's first event took
            # ~1 ms longer when the declaration came first, and a performer that comes, sends a
            # frame and goes never costs a declaration and an undeclaration).
            self._session.put(key, encode(message), **self._qos(command))
            self._undeclared_puts[key] += 1
            if self._undeclared_puts[key] >= _DECLARE_AFTER:
                del self._undeclared_puts[key]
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
        self._declare_pending()

    # -- status -------------------------------------------------------------------------
    def status(self, page: int | None = None, performer: str | None = None) -> Status:
        """Counters now, with one page of performers.

        Parameters
        ----------
        page : int, optional
            The page (from 0) of performers ordered by id, ``status_page`` per page; by default
            the performers with the most frames.
        performer : str, optional
            Only this performer (an empty ``performers`` when it is not known).
        """
        frames, rejected = self.ingest.totals()
        with self._refused_lock:
            for reason, count in self._refused.items():
                rejected[reason] = rejected.get(reason, 0) + count
        names = self.ingest.performer_names()
        size = self.settings.status_page
        pages = max(1, -(-len(names) // size))
        if performer is not None:
            shown = self.ingest.performer_counts([performer])
        elif page is not None:
            shown = self.ingest.performer_counts(sorted(names)[page * size : (page + 1) * size])
        else:
            counts = self.ingest.performer_counts()
            top = sorted(counts, key=lambda name: (-float(counts[name].get("frames", 0)), name))[:size]
            shown = {name: counts[name] for name in top}
        return Status(
            instance=self.settings.instance,
            uptime_s=time.monotonic() - self._started,
            frames=frames,
            rejected=rejected,
            performers=shown,
            vocabulary=self.vocab_name,
            latency_ms={kind: _summary(list(times)) for kind, times in list(self._latency.items()) if times},
            n_performers=len(names),
            performers_evicted=self.ingest.evicted,
            page=page,
            pages=pages,
            rehearsals=self._rehearsal.count if self._rehearsal is not None else 0,
            channels=list(self.vocab.channels),
        )

    def _on_status(self, query: zenoh.Query) -> None:
        key = keys.status(self.settings.prefix, self.settings.instance)
        try:
            page, performer = _status_query(query.parameters)
        except ValueError as error:
            query.reply_err(encode(ErrorReport(reason="schema", detail=str(error)[:500], count=1)))
            return
        query.reply(key, encode(self.status(page, performer)))


def _on_network_thread(callback: Callable[[zenoh.Sample], None]) -> Any:
    """``callback`` as a Zenoh handler run on the network thread that received the sample.

    By default zenoh-python hands every sample to a Python thread of its own, and that
    hand-off cost more than the node's admission checks themselves: during a flood of new
    performers it took a third of a core and, contending for the interpreter lock with the
    worker, delayed established performers' events (p99 49-94 ms against 21-26 ms run on the
    network thread, ``bench/soak.py``). The admission checks never block for long, so they
    may run there; a slow worker then slows the sender (Zenoh's congestion control), not
    the other performers.
    """
    try:
        return zenoh.handlers.Callback(callback, indirect=False)
    except TypeError:  # zenoh-python without the option: its default hand-off
        return callback


def _status_query(parameters: zenoh.Parameters) -> tuple[int | None, str | None]:
    """``page`` and ``performer`` of a status query's parameters, validated."""
    page_text, performer = parameters.get("page"), parameters.get("performer")
    page = None
    if page_text is not None:
        if not page_text.isdigit() or len(page_text) > 9:
            raise ValueError(f"status query: page must be a number from 0, got {page_text[:20]!r}")
        page = int(page_text)
    if performer is not None and not _PERFORMER_ID.match(performer):
        raise ValueError(f"status query: performer {performer[:20]!r} is not 1-64 of [A-Za-z0-9_.-]")
    return page, performer


def _summary(seconds: list[float]) -> dict[str, float]:
    ms = np.asarray(seconds) * 1000.0
    p50, p99 = np.percentile(ms, [50, 99])
    return {"p50": round(float(p50), 3), "p99": round(float(p99), 3), "max": round(float(ms.max()), 3), "n": len(ms)}
