"""The dashboard's process: Zenoh subscriptions in, a page and server-sent events out (aiohttp).

:class:`Watcher` subscribes to the service's keys (actions, behaviors, frames and frame batches,
robot states, errors) and asks for its status once a second (which names the vocabulary's
channels); every message is decoded on Zenoh's
thread and handed to :class:`~clients.dashboard.state.DashboardState`, a message that does not
decode counted by its key. The HTTP side serves the page and its assets (shipped in the
package), ``GET /api/state`` (the page's state as JSON) and ``GET /api/events`` (the same
state pushed ``--rate`` times a second as server-sent events). A browser that does not read
is dropped, not buffered for: each stream holds at most ``_PENDING`` states not yet sent.
The Zenoh session reconnects by itself when the service or the router comes back.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
import threading
import time
from importlib.resources import files
from typing import Any

import orjson
import zenoh
from aiohttp import web

from clients.dashboard.poses import BONES, StickFigures
from clients.dashboard.state import DashboardState
from service import keys
from service.codec import MAX_PAYLOAD, CodecError, parse
from service.schemas import ActionEvent, BehaviorEvent, ErrorReport, FrameBatch, RobotState, Status

__all__ = ["DashboardApp", "Watcher"]

log = logging.getLogger("primitives.dashboard")
#: States queued per event stream at most; a browser further behind is dropped.
_PENDING = 4
#: Bytes a stream may hold unsent in the transport, and in the kernel's send buffer.
_STREAM_BUFFER = 256 * 1024
#: Frames held in Zenoh between two snapshots at most (the newest; a performer's newest is enough).
_FRAME_RING = 256
#: Frame batches held likewise (only the newest is read).
_BATCH_RING = 4
#: Seconds between status queries.
_STATUS_EVERY = 1.0


class Watcher:
    """The dashboard's Zenoh side: subscriptions feeding ``state`` and a status poller."""

    def __init__(self, session: zenoh.Session, state: DashboardState, prefix: str = keys.DEFAULT_PREFIX) -> None:
        self.session = session
        self.state = state
        self.prefix = prefix
        self._stop = threading.Event()
        self._declared: list[Any] = []
        self._frames: Any = None
        self._batches: Any = None
        self._poller: threading.Thread | None = None

    def start(self) -> Watcher:
        """Declare the subscriptions and start polling the status."""
        p = self.prefix
        routes = [
            (keys.actions(p), "action", ActionEvent, lambda m, t: self.state.action(m, t)),
            (keys.behaviors(p), "behavior", BehaviorEvent, lambda m, t: self.state.behavior(m, t)),
            (keys.robot_state(p), "robot_state", RobotState, lambda m, t: self.state.robot(m, t)),
            (keys.errors(p), "error", ErrorReport, lambda m, t: self.state.error(m)),
        ]
        for key, kind, model, take in routes:
            self._declared.append(self.session.declare_subscriber(key, self._handler(kind, model, take)))
        # Not the robots' commands: a subscriber there makes the service build imitation
        # commands for every performer, as for a robot (at 50 performers in batches it took the
        # service from 0.54-0.64 of a core to 0.86, its p99 latency from 20 ms to 1.5 s). The
        # vocabulary's channels, the layout of frames sent by id, come with the status.
        # Frames come at 120 Hz per performer: they wait in a ring inside Zenoh (no Python per
        # frame), and each snapshot takes the newest few (:meth:`drain_frames`).
        self._frames = self.session.declare_subscriber(keys.frames(p), zenoh.handlers.RingChannel(_FRAME_RING))
        self._declared.append(self._frames)
        # A capture stage's batches likewise: the newest holds every performer it streams.
        self._batches = self.session.declare_subscriber(keys.frame_batches(p), zenoh.handlers.RingChannel(_BATCH_RING))
        self._declared.append(self._batches)
        self._poller = threading.Thread(target=self._poll, name="dashboard-status", daemon=True)
        self._poller.start()
        return self

    def _handler(self, kind: str, model: type, take: Any) -> Any:
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                message = parse(sample.payload.to_bytes(), model)
            except CodecError:
                self.state.bad_message(kind)
                return
            take(message, time.monotonic())

        return on_sample

    def drain_frames(self) -> None:
        """The frames waiting in the ring into the state (the newest of each performer kept)."""
        if self._frames is None or self._batches is None:
            return
        now = time.monotonic()
        while (sample := self._frames.try_recv()) is not None:
            performer = keys.performer_of(str(sample.key_expr), self.prefix)
            if performer is None or len(sample.payload) > MAX_PAYLOAD:
                self.state.bad_message("frame")
                continue
            self.state.raw_frame(performer, sample.payload.to_bytes(), now)
        newest = None
        while (sample := self._batches.try_recv()) is not None:
            newest = sample
        if newest is not None:
            # Only the newest batch is decoded: one per tick (about 1 ms for fifty frames).
            try:
                batch = parse(newest.payload.to_bytes(), FrameBatch) if len(newest.payload) <= MAX_PAYLOAD else None
            except CodecError:
                batch = None
            if not isinstance(batch, FrameBatch):
                self.state.bad_message("frame_batch")
                return
            for frame in batch.frames:
                self.state.frame(frame, now)

    def _poll(self) -> None:
        while not self._stop.is_set():
            status, problem = None, None
            try:
                for reply in self.session.get(keys.status(self.prefix), timeout=_STATUS_EVERY):
                    if reply.ok is None:
                        continue
                    try:
                        message = parse(reply.ok.payload.to_bytes(), Status)
                    except CodecError:
                        self.state.bad_message("status")
                        continue
                    assert isinstance(message, Status)
                    status = message
                    break
            except zenoh.ZError as error:
                problem = f"status query failed: {error}"
            if status is None and problem is None:
                problem = "the service does not answer its status query"
            self.state.service_status(status, time.monotonic(), problem)
            self._stop.wait(_STATUS_EVERY / 2 if status is None else _STATUS_EVERY)

    def stop(self) -> None:
        """Stop polling and undeclare everything (the session stays the caller's)."""
        self._stop.set()
        if self._poller is not None:
            self._poller.join(timeout=5)
        for declaration in self._declared:
            with contextlib.suppress(Exception):
                declaration.undeclare()
        self._declared.clear()


class DashboardApp:
    """The page, its assets, ``/api/state`` and ``/api/events``, over one :class:`DashboardState`.

    Parameters
    ----------
    state : DashboardState
    rate : float, default=10
        States pushed per second to each browser.
    """

    def __init__(self, state: DashboardState, rate: float = 10.0, watcher: Watcher | None = None) -> None:
        if rate <= 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.state = state
        self.watcher = watcher
        self.rate = rate
        self.figures = StickFigures()
        self.streams = 0
        self.dropped = 0
        self._clients: set[asyncio.Queue[bytes | None]] = set()
        self._task: asyncio.Task[None] | None = None
        self.app = web.Application()
        self.app.on_startup.append(self._start_broadcast)
        self.app.on_cleanup.append(self._stop_broadcast)
        self.app.add_routes(
            [
                web.get("/", self._index),
                web.get("/static/{name}", self._asset),
                web.get("/api/state", self._api_state),
                web.get("/api/events", self._events),
            ]
        )

    def view(self) -> dict[str, Any]:
        """The page's state: the snapshot with each performer's and robot's stick figure."""
        if self.watcher is not None:
            self.watcher.drain_frames()
        now = time.monotonic()
        snapshot = self.state.snapshot(now)
        for entry in snapshot["performers"]:
            frame = self.state.latest_frame(entry["performer"])
            channels = self.state.channels(frame) if frame is not None else None
            entry["pose"] = self.figures.performer(channels, frame.values) if frame and channels else None
        positions = {r.robot: r.state.positions for r in self.state.robots()}
        for entry in snapshot["robots"]:
            entry["pose"] = self.figures.robot(positions[entry["robot"]])
        snapshot["bones"] = BONES
        snapshot["dashboard"] = {"streams": self.streams, "dropped_streams": self.dropped, "rate": self.rate}
        return snapshot

    async def _index(self, request: web.Request) -> web.Response:
        return web.Response(text=_asset_text("index.html"), content_type="text/html")

    async def _asset(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        kinds = {".js": "application/javascript", ".css": "text/css", ".png": "image/png"}
        kind = next((v for k, v in kinds.items() if name.endswith(k)), None)
        if kind is None or "/" in name or name.startswith("."):
            raise web.HTTPNotFound()
        try:
            body = files("clients.dashboard").joinpath("static", name).read_bytes()
        except (FileNotFoundError, IsADirectoryError):
            raise web.HTTPNotFound() from None
        return web.Response(body=body, content_type=kind)

    async def _api_state(self, request: web.Request) -> web.Response:
        return web.Response(body=orjson.dumps(self.view()), content_type="application/json")

    async def _events(self, request: web.Request) -> web.StreamResponse:
        response = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache"})
        await response.prepare(request)
        # What a stream may hold unsent is bounded in the kernel and in the transport too, so a
        # browser that stops reading blocks its writes (and is dropped) within seconds.
        transport = request.transport
        if transport is not None:
            transport.set_write_buffer_limits(high=_STREAM_BUFFER)
            sock = transport.get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, _STREAM_BUFFER)
        queue: asyncio.Queue[bytes | None] = asyncio.Queue(maxsize=_PENDING)
        self._clients.add(queue)
        self.streams += 1
        try:
            while (payload := await queue.get()) is not None:
                await asyncio.wait_for(response.write(payload), timeout=_PENDING / self.rate)
        except TimeoutError:
            self.dropped += 1  # the browser stopped reading: dropped, not buffered for
        except (ConnectionResetError, asyncio.CancelledError):
            pass
        finally:
            self._clients.discard(queue)
            self.streams -= 1
        return response

    async def _broadcast(self) -> None:
        """One state per tick, computed once, queued to every stream; a full queue drops its stream."""
        loop = asyncio.get_running_loop()
        due = loop.time()
        while True:
            if self._clients:
                # orjson: 1.4 ms for fifty performers' state against json's 9.7 ms (here).
                payload = b"data: " + orjson.dumps(self.view()) + b"\n\n"
                for queue in list(self._clients):
                    try:
                        queue.put_nowait(payload)
                    except asyncio.QueueFull:
                        self.dropped += 1
                        self._clients.discard(queue)
                        queue.get_nowait()
                        queue.put_nowait(None)
            # On a fixed cadence: the time a state takes to make is not added to each period.
            due = max(due + 1.0 / self.rate, loop.time())
            await asyncio.sleep(due - loop.time())

    async def _start_broadcast(self, app: web.Application) -> None:
        self._task = asyncio.create_task(self._broadcast())

    async def _stop_broadcast(self, app: web.Application) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        for queue in list(self._clients):
            with contextlib.suppress(asyncio.QueueFull):
                queue.put_nowait(None)


def _asset_text(name: str) -> str:
    return files("clients.dashboard").joinpath("static", name).read_text(encoding="utf-8")
