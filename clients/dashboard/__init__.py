"""``primitives dashboard``: a browser view of performers, recognized actions and Adonis, live.

One process subscribes to the service's keys and serves a page to any number of browsers
(``--http HOST:PORT``, default ``127.0.0.1:8050``): per performer the current action with its
confidence and how long it has lasted, a timeline of the last minute (``unknown`` hatched), the
behavior in progress, the performer's pose beside Adonis', the robot's tracking and imitation
errors, and the service's frame rate, rejections and latency. ``GET /api/state`` gives the
same state as JSON. The page marks each performer's current action as ``[data-performer=ID]
[data-role=action]`` for scripts and tests. Its assets ship in the package (no CDN).

    primitives dashboard --connect tcp/127.0.0.1:7447 --http 127.0.0.1:8050
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import threading
from typing import Any

import zenoh

from clients.dashboard.state import DashboardState
from primitives.errors import PrimitivesError
from service.zconfig import add_zenoh_arguments, config_from_args, insert_setting, open_session, zenoh_settings

__all__ = ["DashboardServer", "dashboard_command", "parse_http"]


def parse_http(text: str) -> tuple[str, int]:
    """``HOST:PORT`` as a pair; a port of 0 takes a free one."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise PrimitivesError(f"--http must be HOST:PORT, e.g. 127.0.0.1:8050, got {text!r}")
    return host.strip("[]"), int(port)


class DashboardServer:
    """The dashboard on a Zenoh session: subscriptions, and the HTTP server in a thread of its own.

    Parameters
    ----------
    session : zenoh.Session
    host, port : str, int
        Where to serve (port 0: a free one; :attr:`url` says which).
    prefix : str
    rate : float
        Page updates per second.
    history_seconds : float
    max_performers : int
    """

    def __init__(
        self,
        session: zenoh.Session,
        host: str = "127.0.0.1",
        port: int = 8050,
        prefix: str = "primitives",
        rate: float = 10.0,
        history_seconds: float = 60.0,
        max_performers: int = 50,
    ) -> None:
        # The HTTP side (aiohttp) and the stick figures (MuJoCo) are imported here, not with the
        # module: ``primitives --help`` imports every command's module, and with them at the top
        # it took 2.6 s against 1.9 s (three runs each here).
        from clients.dashboard.server import DashboardApp, Watcher

        self.state = DashboardState(history_seconds, max_performers)
        self.watcher = Watcher(session, self.state, prefix)
        self.app = DashboardApp(self.state, rate, self.watcher)
        self.host, self.port = host, port
        self.url = ""
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None

    def start(self) -> DashboardServer:
        """Subscribe and serve; returns once the page is reachable at :attr:`url` (again: nothing)."""
        if self._thread is not None:
            return self
        self.watcher.start()
        self._thread = threading.Thread(target=self._serve, name="dashboard-http", daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self._failure is not None:
            self.watcher.stop()
            raise PrimitivesError(f"dashboard cannot serve on {self.host}:{self.port}: {self._failure}")
        return self

    def _serve(self) -> None:
        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(self._main())
        except BaseException as error:  # reported by start(), on the caller's thread
            self._failure = error
            self._ready.set()
        finally:
            self._loop.close()

    async def _main(self) -> None:
        from aiohttp import web

        self._stop = asyncio.Event()
        runner = web.AppRunner(self.app.app, handle_signals=False)
        await runner.setup()
        site = web.TCPSite(runner, self.host, self.port)
        await site.start()
        server = site._server
        sockets = getattr(server, "sockets", None) or []
        port = sockets[0].getsockname()[1] if sockets else self.port
        self.url = f"http://{self.host}:{port}/"
        self._ready.set()
        try:
            await self._stop.wait()
        finally:
            await runner.cleanup()

    def stop(self) -> None:
        """Stop serving and undeclare the subscriptions."""
        if self._loop is not None and self._stop is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout=10)
        self.watcher.stop()

    def __enter__(self) -> DashboardServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def dashboard_command(parser: argparse.ArgumentParser) -> Any:
    """Serve a live browser view of the performers, their recognized actions and Adonis."""
    parser.add_argument("--http", default="127.0.0.1:8050", help="HOST:PORT to serve the page on (default %(default)s)")
    parser.add_argument("--rate", type=float, default=10.0, help="page updates per second (default %(default)s)")
    parser.add_argument("--history-seconds", type=float, default=60.0, help="timeline length (default %(default)s)")
    parser.add_argument("--max-performers", type=int, default=50, help="performers shown at most (default %(default)s)")
    parser.add_argument(
        "--nice",
        type=int,
        default=10,
        help="lower the process's CPU priority by this much (default %(default)s; 0 keeps it): on a "
        "machine shared with the service, the service comes first",
    )
    add_zenoh_arguments(parser)

    def run(args: argparse.Namespace) -> int:
        host, port = parse_http(args.http)
        if not 0 <= args.nice <= 19:
            raise PrimitivesError(f"--nice must be 0 to 19, got {args.nice}")
        if args.nice:
            os.nice(args.nice)
        if args.rate <= 0 or args.history_seconds <= 0 or args.max_performers < 1:
            raise PrimitivesError("--rate and --history-seconds must be > 0, --max-performers >= 1")
        config = config_from_args(args)
        # Keep trying the endpoints instead of failing: the service or router may come later.
        insert_setting(config, "connect/exit_on_failure", False)
        insert_setting(config, "connect/timeout_ms", -1)
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        with open_session(config) as session:
            prefix = zenoh_settings(args).prefix
            with DashboardServer(
                session, host, port, prefix, args.rate, args.history_seconds, args.max_performers
            ) as server:
                print(f"dashboard: {server.url}", flush=True)
                while not stop.wait(0.5):
                    pass
        return 0

    return run
