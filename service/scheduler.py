"""Frames waiting for the service's worker: one lane per performer, served round robin, all bounded.

Zenoh's threads put payloads into :class:`FairQueue`; the worker takes them one at a time, or
a round of several performers' at once (:meth:`FairQueue.get_round`). Each
performer has a lane of its own, and the lanes that hold frames are served in turn, one frame
each, so a performer that sends a burst waits behind itself. Lanes never served yet (new
performers, whose first frame costs a pipeline and new keys) form a class of their own, and
the two classes share the worker by *time*, not by frames: while established performers have
frames waiting, new lanes get at most ``fresh_share`` of the worker's time (the worker says
what each payload cost in :meth:`FairQueue.done`; other background work, such as evictions,
is charged with :meth:`FairQueue.charge`). The class behind in its share goes next (start-time
fair queueing of the two classes), so with equal costs and a share of one half they
alternate. When only one class has frames waiting it takes the worker whole, and the two
classes' accounts meet, so that neither banks the time it was alone. A new performer's first
frame costs several established frames (a pipeline, a first decision, new keys): counting
frames, a flood of new performers slowed every established one below its frame rate, and
its frames waited seconds; counting time, the flood takes at most its share, and an
established frame waits for about the one new frame being handled when it arrived. The queue
is bounded four ways, each refusal a reason the node counts:

- ``capacity``: the number of lanes (live performers) is at its limit;
- ``rate``: new lanes are opened at most ``new_per_second`` (a token bucket with ``new_burst``);
- ``overload``: a lane holds ``lane_items`` frames or ``lane_bytes`` of payload, all lanes
  ``max_items``, or their payloads ``max_bytes`` (so one performer's big payloads cannot fill
  the budget the others share).

Lanes are closed by the worker (:meth:`FairQueue.release`) when their performer is evicted or
never got a pipeline; a lane that has frames waiting is never closed.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

__all__ = ["FairQueue", "TokenBucket", "Verdict", "Waiting"]

#: What :meth:`FairQueue.put` says of a payload.
Verdict = Literal["ok", "overload", "capacity", "rate", "closed"]


@dataclass(frozen=True, slots=True)
class Waiting:
    """One payload as it arrived: its performer, bytes and arrival time (``perf_counter``).

    ``joint_state``: the payload is a CDR ``sensor_msgs/msg/JointState`` (with its Zenoh
    ``attachment``, if any), not a native frame.
    """

    performer: str
    payload: bytes
    received: float
    joint_state: bool = False
    attachment: bytes | None = None
    #: A frame of a frame batch, already decoded from msgpack but not validated (``payload``
    #: is then empty), and its share of the batch's bytes.
    decoded: dict[str, Any] | None = None
    share: int = 0

    @property
    def size(self) -> int:
        """Bytes the payload counts for in the queue's bounds."""
        return len(self.payload) + self.share


class TokenBucket:
    """At most ``rate`` events per second on average, ``burst`` at once.

    Parameters
    ----------
    rate : float
        Tokens added per second (> 0).
    burst : float
        Tokens the bucket holds at most (>= 1); it starts full.
    clock : callable, optional
        Seconds, monotonic.
    """

    def __init__(self, rate: float, burst: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not rate > 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        if not burst >= 1:
            raise ValueError(f"burst must be >= 1, got {burst}")
        self.rate = float(rate)
        self.burst = float(burst)
        self._clock = clock
        self._tokens = self.burst
        self._at = clock()

    def take(self) -> bool:
        """Spend a token if there is one."""
        now = self._clock()
        self._tokens = min(self.burst, self._tokens + (now - self._at) * self.rate)
        self._at = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


class FairQueue:
    """Per-performer lanes of waiting payloads, served round robin; thread-safe.

    Parameters
    ----------
    max_lanes : int
        Performers that may have a lane at once.
    lane_items : int
        Payloads one lane may hold.
    max_items : int
        Payloads all lanes may hold together.
    max_bytes : int
        Bytes all waiting payloads may hold together.
    lane_bytes : int, optional
        Bytes one lane's payloads may hold (default: ``max_bytes``).
    new_per_second : float
        Lanes opened per second at most (on average).
    new_burst : float
        Lanes opened at once at most.
    fresh_share : float, optional
        Share of the worker's time (0-1, exclusive) that new lanes get while established lanes
        have frames waiting.
    clock : callable, optional
        Seconds, monotonic (for the token bucket).
    """

    def __init__(
        self,
        max_lanes: int,
        lane_items: int,
        max_items: int,
        max_bytes: int,
        new_per_second: float,
        new_burst: float,
        lane_bytes: int | None = None,
        fresh_share: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        for name, value in (
            ("max_lanes", max_lanes),
            ("lane_items", lane_items),
            ("max_items", max_items),
            ("max_bytes", max_bytes),
            ("lane_bytes", max_bytes if lane_bytes is None else lane_bytes),
        ):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if not 0.0 < fresh_share < 1.0:
            raise ValueError(f"fresh_share must be in (0, 1), got {fresh_share}")
        self.max_lanes = max_lanes
        self.lane_items = lane_items
        self.max_items = max_items
        self.max_bytes = max_bytes
        self.lane_bytes = max_bytes if lane_bytes is None else lane_bytes
        self._bucket = TokenBucket(new_per_second, new_burst, clock)
        self._lanes: dict[str, deque[Waiting]] = {}
        self._lane_bytes: dict[str, int] = {}  # bytes waiting per lane
        self._ring: deque[str] = deque()  # established lanes that hold payloads, each once, in serving order
        self._fresh: deque[str] = deque()  # lanes never served yet, in arrival order
        self._established: set[str] = set()
        # Start-time fair queueing of two classes: each one's work so far divided by its share
        # (seconds); the class waiting with the smaller figure goes next, ties alternate.
        self._weight = {True: fresh_share, False: 1.0 - fresh_share}
        self._virtual = {True: 0.0, False: 0.0}
        self._taken_fresh = False  # the class of the payload last taken; on a tie, the other goes
        self._cond = threading.Condition()
        self._items = 0
        self._bytes = 0
        self._busy = 0  # taken by the worker, not yet done
        self._round = 0  # taken by the last get
        self._closed = False

    # -- producers (Zenoh's threads) ----------------------------------------------------
    def put(self, item: Waiting) -> Verdict:
        """Queue a payload in its performer's lane (opening one if allowed)."""
        size = item.size
        with self._cond:
            if self._closed:
                return "closed"
            lane = self._lanes.get(item.performer)
            if lane is None:
                if len(self._lanes) >= self.max_lanes:
                    return "capacity"
                if self._items >= self.max_items or self._bytes + size > self.max_bytes or size > self.lane_bytes:
                    return "overload"
                if not self._bucket.take():
                    return "rate"
                lane = self._lanes[item.performer] = deque()
            elif (
                len(lane) >= self.lane_items
                or self._lane_bytes.get(item.performer, 0) + size > self.lane_bytes
                or self._items >= self.max_items
                or self._bytes + size > self.max_bytes
            ):
                return "overload"
            lane.append(item)
            self._items += 1
            self._bytes += size
            self._lane_bytes[item.performer] = self._lane_bytes.get(item.performer, 0) + size
            if len(lane) == 1:
                (self._ring if item.performer in self._established else self._fresh).append(item.performer)
            self._cond.notify()
        return "ok"

    # -- the worker ---------------------------------------------------------------------
    def get(self, timeout: float | None = None) -> Waiting | None:
        """The next payload, round robin over the lanes; None after ``timeout`` seconds or when closed and empty."""
        taken = self.get_round(1, timeout)
        return taken[0] if taken else None

    def get_round(self, max_items: int, timeout: float | None = None) -> list[Waiting]:
        """The next payloads: up to ``max_items`` of established lanes, each of a different
        performer, in serving order; or one of a new lane (its class's turn). Empty after
        ``timeout`` seconds or when closed and empty. :meth:`done` is told once for them all.
        """
        if max_items < 1:
            raise ValueError(f"max_items must be >= 1, got {max_items}")
        with self._cond:
            if not self._ring and not self._fresh and not self._closed:
                self._cond.wait(timeout)
            if not self._ring and not self._fresh:
                return []
            if self._fresh and self._ring:
                ahead = self._virtual[True] - self._virtual[False]
                take_fresh = ahead < 0 or (ahead == 0 and not self._taken_fresh)
            else:
                # One class alone: the two figures meet, so that neither banks the time it
                # was alone (or idle) against the other later.
                take_fresh = bool(self._fresh)
                self._virtual[True] = self._virtual[False] = max(self._virtual.values())
            self._taken_fresh = take_fresh
            # Each lane of the ring at most once: a lane served goes back to its end.
            count = 1 if take_fresh else min(max_items, len(self._ring))
            taken = [self._take(self._fresh if take_fresh else self._ring) for _ in range(count)]
            self._busy += len(taken)
            self._round = len(taken)
            return taken

    def _take(self, lanes: deque[str]) -> Waiting:
        performer = lanes.popleft()
        self._established.add(performer)
        lane = self._lanes[performer]
        item = lane.popleft()
        if lane:
            self._ring.append(performer)
            self._lane_bytes[performer] -= item.size
        else:
            del self._lane_bytes[performer]
        self._items -= 1
        self._bytes -= item.size
        return item

    def done(self, seconds: float = 0.0) -> None:
        """The payloads last taken have been handled, in ``seconds`` of the worker's time."""
        with self._cond:
            self._busy = max(0, self._busy - self._round)
            self._virtual[self._taken_fresh] += max(0.0, seconds) / self._weight[self._taken_fresh]

    def charge(self, seconds: float) -> None:
        """Count ``seconds`` of the worker's background work (evictions, ...) to the new lanes' share."""
        with self._cond:
            self._virtual[True] += max(0.0, seconds) / self._weight[True]

    @property
    def established_waiting(self) -> bool:
        """Whether an established performer has a frame waiting."""
        with self._cond:
            return bool(self._ring)

    def release(self, performer: str) -> bool:
        """Close ``performer``'s lane if it holds no payload; whether it is closed now."""
        with self._cond:
            lane = self._lanes.get(performer)
            if lane is None:
                return True
            if lane:
                return False
            del self._lanes[performer]
            self._established.discard(performer)
            return True

    def close(self) -> None:
        """Refuse new payloads (``closed``) and wake the worker; waiting ones stay to be taken."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def drop_all(self) -> int:
        """Discard every waiting payload; how many were discarded."""
        with self._cond:
            dropped = self._items
            for lane in self._lanes.values():
                lane.clear()
            self._lane_bytes.clear()
            self._ring.clear()
            self._fresh.clear()
            self._items = 0
            self._bytes = 0
            return dropped

    # -- reading ------------------------------------------------------------------------
    @property
    def pending(self) -> int:
        """Payloads waiting or being handled."""
        with self._cond:
            return self._items + self._busy

    @property
    def waiting_bytes(self) -> int:
        """Bytes of the payloads waiting."""
        with self._cond:
            return self._bytes

    @property
    def lanes(self) -> int:
        """Performers with a lane."""
        with self._cond:
            return len(self._lanes)
