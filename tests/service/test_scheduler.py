"""The worker's queue: lanes per performer served round robin, every bound a reason."""

from __future__ import annotations

import threading

import pytest

from service.scheduler import FairQueue, TokenBucket, Waiting


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def item(performer: str, n: int = 10, i: int = 0) -> Waiting:
    return Waiting(performer, bytes([i % 256]) * n, float(i))


def queue(clock: Clock | None = None, **kw: float) -> FairQueue:
    settings = {
        "max_lanes": 100,
        "lane_items": 100,
        "max_items": 1000,
        "max_bytes": 10**6,
        "new_per_second": 1000.0,
        "new_burst": 1000.0,
    }
    settings.update(kw)
    return FairQueue(**settings, clock=clock or Clock())  # type: ignore[arg-type]


def drain(q: FairQueue) -> list[tuple[str, float]]:
    out = []
    while (got := q.get(timeout=0)) is not None:
        out.append((got.performer, got.received))
        q.done()
    return out


def test_lanes_are_served_round_robin_in_arrival_order_within_each() -> None:
    q = queue()
    for i in range(5):
        assert q.put(item("burst", i=i)) == "ok"
    assert q.put(item("quiet", i=100)) == "ok"
    assert q.put(item("late", i=200)) == "ok"
    # The burst waits behind itself; new performers and established ones take turns.
    assert drain(q) == [
        ("burst", 0.0),
        ("burst", 1.0),
        ("quiet", 100.0),
        ("burst", 2.0),
        ("late", 200.0),
        ("burst", 3.0),
        ("burst", 4.0),
    ]
    assert q.pending == 0 and q.waiting_bytes == 0
    for i in range(3):  # established lanes go round robin among themselves
        q.put(item("burst", i=10 + i))
        q.put(item("quiet", i=110 + i))
    assert [p for p, _ in drain(q)] == ["burst", "quiet"] * 3


def test_a_flood_of_new_performers_does_not_hold_back_an_established_one() -> None:
    q = queue(max_lanes=2000, max_items=2000, new_burst=2000.0)
    q.put(item("live", i=0))
    assert drain(q) == [("live", 0.0)]  # served once: established
    for k in range(1000):
        q.put(item(f"new{k}", i=k))
    for i in range(1, 6):
        q.put(item("live", i=i))
    order = [p for p, _ in drain(q)]
    # Every other frame is the established performer's until its frames are done.
    assert [i for i, p in enumerate(order) if p == "live"] == [0, 2, 4, 6, 8]
    assert len(order) == 1005


def test_every_bound_is_a_reason() -> None:
    q = queue(max_lanes=2, lane_items=3, max_items=5, max_bytes=10**6)
    assert [q.put(item("a", i=i)) for i in range(4)] == ["ok", "ok", "ok", "overload"]  # the lane is full
    assert q.put(item("b")) == "ok"
    assert q.put(item("c")) == "capacity"  # two lanes live
    assert q.put(item("b")) == "ok"
    assert q.put(item("b")) == "overload"  # five frames wait in all
    small = queue(max_bytes=25)
    assert small.put(item("a", 20)) == "ok" and small.put(item("a", 20)) == "overload"
    assert small.put(item("b", 20)) == "overload"  # no lane is opened for what cannot be queued
    assert small.lanes == 1
    # One performer's payloads cannot take the byte budget the others share.
    shared = queue(max_bytes=100, lane_bytes=40)
    assert [shared.put(item("big", 20)) for _ in range(3)] == ["ok", "ok", "overload"]
    assert shared.put(item("other", 20)) == "ok" and shared.put(item("other", 20)) == "ok"
    assert shared.put(item("new", 41)) == "overload" and shared.lanes == 2
    assert shared.get(timeout=0) is not None  # a frame taken frees its lane's bytes
    shared.done()
    assert shared.put(item("big", 20)) == "ok"
    assert drain(shared) and shared.waiting_bytes == 0
    assert shared.put(item("big", 40)) == "ok"


def test_new_lanes_are_rate_limited_and_the_bucket_refills() -> None:
    clock = Clock()
    q = queue(clock, new_per_second=10.0, new_burst=3.0)
    assert [q.put(item(f"p{i}")) for i in range(5)] == ["ok", "ok", "ok", "rate", "rate"]
    assert q.put(item("p0")) == "ok"  # performers with a lane are not limited
    clock.now += 0.1
    assert q.put(item("p3")) == "ok" and q.put(item("p4")) == "rate"
    clock.now += 10.0
    assert [q.put(item(f"n{i}")) for i in range(4)] == ["ok", "ok", "ok", "rate"]  # burst, not 100 tokens
    with pytest.raises(ValueError, match="rate must be > 0"):
        TokenBucket(0.0, 1.0)


def test_a_lane_is_released_only_when_empty() -> None:
    q = queue(max_lanes=1)
    q.put(item("a"))
    assert not q.release("a")
    assert drain(q) == [("a", 0.0)]
    assert q.release("a") and q.lanes == 0
    assert q.put(item("b")) == "ok"  # the place is free again


def test_close_keeps_what_waits_and_drop_all_counts_it() -> None:
    q = queue()
    for i in range(3):
        q.put(item("a", i=i))
    q.close()
    assert q.put(item("a")) == "closed"
    got = q.get(timeout=0)
    assert got is not None and got.received == 0.0
    q.done()
    assert q.drop_all() == 2 and q.get(timeout=0) is None and q.pending == 0


def test_a_waiting_worker_wakes_on_put() -> None:
    q = queue()
    got: list[Waiting | None] = []
    worker = threading.Thread(target=lambda: got.append(q.get(timeout=10)))
    worker.start()
    q.put(item("a"))
    worker.join(5)
    assert not worker.is_alive() and got and got[0] is not None and got[0].performer == "a"


def test_costly_new_lanes_get_their_share_of_time_not_of_frames() -> None:
    q = queue(max_lanes=2000, max_items=2000, new_burst=2000.0, fresh_share=0.2)
    q.put(item("live", i=0))
    assert q.get(timeout=0) is not None
    q.done(0.001)
    for k in range(100):
        q.put(item(f"new{k}", i=k))
    for i in range(1, 101):
        q.put(item("live", i=i))
    spent = {"live": 0.0, "new": 0.0}
    order = []
    while (got := q.get(timeout=0)) is not None:
        kind = "live" if got.performer == "live" else "new"
        cost = 0.001 if kind == "live" else 0.008  # a first frame costs eight established ones
        spent[kind] += cost
        order.append(kind)
        q.done(cost)
        if order.count("live") == 100:
            break
    # While the established performer had frames waiting, new lanes took a fifth of the time.
    assert spent["new"] / (spent["new"] + spent["live"]) == pytest.approx(0.2, abs=0.05)
    # ... and never two new frames in a row.
    assert "new,new" not in ",".join(order)
    # Alone, new lanes take the worker whole; a share banked while alone does not starve the
    # established performer later, nor the reverse.
    rest = [p for p, _ in drain(q)]
    assert all(p.startswith("new") for p in rest) and len(rest) == 100 - order.count("new")
    for i in range(3):
        q.put(item("live", i=200 + i))
        q.put(item(f"late{i}", i=300 + i))
    assert [p[:4] for p, _ in drain(q)] == ["live", "late", "live", "late", "live", "late"]


def test_background_work_counts_against_the_new_lanes_share() -> None:
    q = queue(fresh_share=0.5)
    q.put(item("live", i=0))
    q.get(timeout=0)
    q.done(0.001)
    q.put(item("live", i=1))
    q.put(item("live", i=2))
    q.put(item("new", i=3))
    q.charge(0.01)  # ten established frames' worth of evictions
    assert [p for p, _ in drain(q)] == ["live", "live", "new"]
    with pytest.raises(ValueError, match="fresh_share"):
        queue(fresh_share=1.0)


def test_a_round_takes_each_established_lane_once_and_a_new_lane_alone() -> None:
    q = queue()
    for name in ("a", "b", "c"):
        q.put(item(name, i=0))
        assert [w.performer for w in q.get_round(8, timeout=0)] == [name]  # new lanes: one each
        q.done()
    for i in range(1, 4):
        for name in ("a", "b", "c"):
            q.put(item(name, i=i))
    q.put(item("new", i=9))
    rounds = []
    while taken := q.get_round(8, timeout=0):
        assert q.pending == 10 - sum(map(len, rounds))
        rounds.append([(w.performer, w.received) for w in taken])
        q.done(0.001)
    assert q.pending == 0
    # The new lane alone in its round; the established lanes each at most once per round, in
    # serving order, each lane's frames in arrival order.
    assert [("new", 9.0)] in rounds
    established = [r for r in rounds if r != [("new", 9.0)]]
    assert established == [[(n, float(i)) for n in "abc"] for i in (1, 2, 3)]
    for i in range(3):
        for name in ("a", "b", "c"):
            q.put(item(name, i=i))
    assert [w.performer for w in q.get_round(2, timeout=0)] == ["a", "b"]  # at most max_items
    q.done()
    assert [w.performer for w in q.get_round(8, timeout=0)] == ["c", "a", "b"]
    q.done()
    with pytest.raises(ValueError, match="max_items must be >= 1"):
        q.get_round(0)
