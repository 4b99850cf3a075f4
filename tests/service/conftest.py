"""Real Zenoh sessions on loopback for the service tests; every session is closed."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator

import pytest
import zenoh

from clients.stream import wait_matched
from service.zconfig import zenoh_config


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def client(endpoint: str) -> Callable[[], zenoh.Session]:
    """Opens client-side peer sessions connected to ``endpoint``; closes them after the test."""
    sessions: list[zenoh.Session] = []

    def open_session() -> zenoh.Session:
        session = zenoh.open(zenoh_config("peer", connect=[endpoint]))
        sessions.append(session)
        return session

    yield open_session  # type: ignore[misc]
    for s in sessions:
        s.close()


class Collector:
    """Collects decoded messages from a subscription, thread-safely."""

    def __init__(self) -> None:
        self.items: list[object] = []
        self.lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        from service.codec import parse

        with self.lock:
            self.items.append(parse(sample.payload.to_bytes()))

    def wait(self, predicate: Callable[[list[object]], bool], timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(self.items):
                    return True
            time.sleep(0.01)
        return False


def wait_for_match(publisher: zenoh.Publisher, timeout: float = 10.0) -> None:
    if not wait_matched(publisher, timeout):
        raise TimeoutError("no subscriber matched the publisher")


@pytest.fixture
def collector() -> Iterator[type[Collector]]:
    yield Collector
