"""The service over real Zenoh sessions on loopback: equivalence with offline, bad input, status."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh

from clients.stream import stream_joint_states
from primitives.data.io.ros2 import JOINT_STATE
from primitives.data.synthetic import perform
from primitives.recognize.recognizer import OnlineRecognizer
from primitives.vocab.manifest import RecognizerSettings
from primitives.vocab.vocabulary import Vocabulary
from service import keys
from service.codec import MAX_PAYLOAD, encode, parse
from service.node import ServiceNode
from service.ros2 import JOINT_STATE_KEY, rmw_key
from service.schemas import ActionEvent, ErrorReport, Frame, FrameBatch, Status, layout_id
from service.settings import ServiceSettings
from service.zconfig import zenoh_config
from tests.service.conftest import wait_for_match


def start(vocab: Vocabulary, endpoint: str, **kw: object) -> ServiceNode:
    return ServiceNode(vocab, ServiceSettings(listen=[endpoint], **kw), "test").start()  # type: ignore[arg-type]


def frame_labels_from_events(events: list[ActionEvent], n_frames: int) -> np.ndarray:
    labels = np.full(n_frames, "", dtype=object)
    starts = sorted((e.seq, e.label) for e in events if e.phase == "start")
    for (seq, label), nxt in zip(starts, [*starts[1:], (n_frames, "")], strict=True):
        labels[seq : nxt[0]] = label
    return labels


def stream(
    session: zenoh.Session,
    performer: str,
    values: np.ndarray,
    channels: list[str],
    fps: float,
    first: int = 0,
    paced: bool = False,
) -> None:
    """Publish ``values`` as frames from ``first`` on, as fast as possible or, ``paced``, at ``fps``."""
    pub = session.declare_publisher(keys.frames(performer=performer), congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for_match(pub)
    began = time.perf_counter()
    for i, v in enumerate(values, start=first):
        if paced:
            time.sleep(max(0.0, began + (i - first) / fps - time.perf_counter()))
        frame = Frame(performer=performer, seq=i, t=i / fps, values=v.tolist(), layout=layout_id(channels))
        pub.put(encode(frame))
    pub.undeclare()


def wait_listening(node: ServiceNode, listening: bool, timeout: float = 10.0) -> bool:
    """Whether the node's view of a robot subscribing reaches ``listening`` within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while node.robot_listening != listening and time.monotonic() < deadline:
        time.sleep(0.01)
    return node.robot_listening == listening


def offline_labels(vocab: Vocabulary, values: np.ndarray) -> np.ndarray:
    rec = OnlineRecognizer(vocab)
    return np.array([rec.push(v).label for v in values], dtype=object)


def assert_matches_offline(actions, vocab: Vocabulary, values: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """The published action events give, frame by frame, the offline recognizer's labels."""
    expected = offline_labels(vocab, values)
    n_changes = int(np.sum(expected[1:] != expected[:-1])) + 1
    assert actions.wait(lambda items: sum(1 for a in items if a.phase == "start") >= n_changes, 30)
    got = frame_labels_from_events([a for a in actions.items if isinstance(a, ActionEvent)], len(values))
    assert np.array_equal(got, expected)


def test_the_network_changes_nothing(synthetic_vocab: Vocabulary, endpoint: str, client, collector) -> None:  # type: ignore[no-untyped-def]
    test = perform(seed=21).motion
    node = start(synthetic_vocab, endpoint)
    try:
        session = client()
        actions = collector()
        sub = session.declare_subscriber(keys.actions(performer="p1"), actions)
        commands = collector()
        sub2 = session.declare_subscriber(keys.commands(robot="adonis"), commands)
        time.sleep(0.3)
        stream(session, "p1", test.values, list(test.channels), test.fps)
        assert node.wait_idle(30, received=len(test.values))
        assert_matches_offline(actions, synthetic_vocab, test.values)
        assert commands.wait(lambda items: len(items) > 0)
        command = commands.items[0]
        assert command.channels == list(synthetic_vocab.channels) and command.n_targets > 10
        latency = node.status().latency_ms  # time inside the service, per event kind
        starts = sum(1 for a in actions.items if a.phase == "start")
        assert 1 <= latency["action"]["n"] <= starts and 1 <= latency["command"]["n"] <= len(commands.items)
        assert all(0 < v["p50"] <= v["p99"] <= v["max"] for v in latency.values())
        sub.undeclare()
        sub2.undeclare()
    finally:
        node.stop()


@pytest.mark.parametrize("rehearse", [0.0, 0.002])
def test_an_idle_worker_rehearses_before_a_paced_performers_decisions(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, collector, rehearse: float
) -> None:
    test = perform(seed=21).motion
    values = test.values[: int(3 * test.fps)]
    node = start(synthetic_vocab, endpoint, rehearse_seconds=rehearse)
    try:
        session = client()
        actions = collector()
        sub = session.declare_subscriber(keys.actions(performer="p1"), actions)
        time.sleep(0.3)
        stream(session, "p1", values, list(test.channels), test.fps, paced=True)
        assert node.wait_idle(30, received=len(values))
        assert_matches_offline(actions, synthetic_vocab, values)
        status = node.status()
        # The throwaway performer is in no count, and the live one's frames are all there.
        assert status.frames == len(values) and "rehearsal" not in status.performers and not status.rejected
        decisions = len(values) // OnlineRecognizer(synthetic_vocab).every
        if rehearse:
            # At most one per decision frame, one for the frame expected after the last, and the
            # warm-up's; on a quiet machine nearly all.
            assert decisions // 4 <= status.rehearsals <= decisions + 2
        else:
            assert status.rehearsals == 0
        sub.undeclare()
    finally:
        node.stop()


_FIRST_PERFORMER = """
import json, sys
import zenoh
from primitives.compiled import loaded
from primitives.data.synthetic import perform
from primitives.vocab.vocabulary import Vocabulary
from service import keys
from service.codec import encode
from service.node import ServiceNode
from service.schemas import Frame, layout_id
from service.settings import ServiceSettings
from service.zconfig import zenoh_config

vocab = Vocabulary.load(sys.argv[1])
node = ServiceNode(vocab, ServiceSettings(listen=[sys.argv[2]]), "test").start()
try:
    warm = loaded()
    test = perform(seed=21).motion
    with zenoh.open(zenoh_config("peer", connect=[sys.argv[2]])) as session:
        pub = session.declare_publisher(keys.frames(performer="p1"), congestion_control=zenoh.CongestionControl.BLOCK)
        lid = layout_id(list(vocab.channels))
        for i, row in enumerate(test.values):
            pub.put(encode(Frame(performer="p1", seq=i, t=i / test.fps, values=row.tolist(), layout=lid)))
        assert node.wait_idle(30, received=len(test.values))
        pub.undeclare()
    print(json.dumps({"warm": warm, "after": loaded(), "actions": node.published["action"]}))
finally:
    node.stop()
"""


def test_the_warm_up_leaves_no_kernel_to_load_for_a_live_performer(
    synthetic_vocab: Vocabulary, endpoint: str, tmp_path: Path
) -> None:
    # A fresh process, so that nothing was loaded before the service's warm-up: a kernel's first
    # call compiles it or loads it from Numba's cache, milliseconds on a live performer's frame.
    path = synthetic_vocab.save(tmp_path / "v.vocab")
    run = subprocess.run(
        [sys.executable, "-c", _FIRST_PERFORMER, str(path), endpoint], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr[-2000:]
    got = json.loads(run.stdout.strip().splitlines()[-1])
    live = {
        "primitives.recognize.kernels._store", "primitives.recognize.kernels._describe",
        "primitives.recognize.kernels._nearest", "primitives.isomap.projection._project_one",
        "service.filtering._steady_frames",
    }  # fmt: skip
    assert got["actions"] >= 4
    assert live <= {name for name, signatures in got["warm"].items() if signatures >= 1}
    assert got["after"] == got["warm"]


def test_commands_are_built_only_for_imitated_performers_while_a_robot_listens(
    synthetic_vocab: Vocabulary, endpoint: str, client, collector
) -> None:  # type: ignore[no-untyped-def]
    test = perform(seed=21).motion
    half = len(test.values) // 2
    node = start(synthetic_vocab, endpoint, imitate="p-a")
    try:
        session = client()
        time.sleep(0.3)
        assert not node.robot_listening
        stream(session, "p-a", test.values[:half], list(test.channels), test.fps)
        assert node.wait_idle(30, received=half)
        alone = node.status(performer="p-a").performers["p-a"]
        # Actions were recognized and commands were due, but none was built: no robot listened.
        assert int(alone["actions"]) >= 2 and alone["commands"] == 0 and int(alone["commands_unheard"]) >= 2
        commands = collector()
        sub = session.declare_subscriber(keys.commands(robot="adonis"), commands)
        assert wait_listening(node, True)
        stream(session, "p-b", test.values, list(test.channels), test.fps)
        assert node.wait_idle(30, received=half + len(test.values))
        assert commands.items == []  # p-b is not imitated
        stream(session, "p-a", test.values[half:], list(test.channels), test.fps, first=half)
        assert node.wait_idle(30, received=2 * len(test.values))
        assert commands.wait(lambda items: len(items) >= 2)
        assert {c.performer for c in commands.items} == {"p-a"}  # type: ignore[attr-defined]
        other = node.status(performer="p-b").performers["p-b"]
        assert other["commands"] == 0 and int(other["commands_unheard"]) >= 2
        assert int(node.status(performer="p-a").performers["p-a"]["commands"]) >= 2
        sub.undeclare()
        assert wait_listening(node, False)
    finally:
        node.stop()
    with pytest.raises(ValueError, match="imitate must be a key-expression chunk, got 'a\\*'"):
        ServiceNode(synthetic_vocab, ServiceSettings(imitate="a*"), "test")


def test_the_service_sees_a_robot_behind_a_router(synthetic_vocab: Vocabulary, endpoint: str) -> None:
    # The deployment of the README: a router, the service and the robot its clients.
    with zenoh.open(zenoh_config("router", listen=[endpoint])):
        node = ServiceNode(synthetic_vocab, ServiceSettings(connect=[endpoint], mode="client"), "test").start()
        try:
            assert not node.robot_listening
            with zenoh.open(zenoh_config("client", connect=[endpoint])) as robot:
                sub = robot.declare_subscriber(keys.commands(robot="adonis"), lambda _: None)
                assert wait_listening(node, True)
                sub.undeclare()
                assert wait_listening(node, False)
        finally:
            node.stop()


def test_the_service_decodes_as_the_vocabulary_says(
    synthetic_vocab: Vocabulary, endpoint: str, client, collector
) -> None:  # type: ignore[no-untyped-def]
    vocab = synthetic_vocab.with_recognizer(RecognizerSettings(decoder="duration", duration_share=0.75))
    test = perform(seed=23).motion
    values = test.values[:900]
    # The setting matters here: the duration decoder reports other labels than the default.
    assert not np.array_equal(offline_labels(vocab, values), offline_labels(synthetic_vocab, values))
    node = start(vocab, endpoint)
    try:
        session = client()
        actions = collector()
        sub = session.declare_subscriber(keys.actions(performer="p-dur"), actions)
        time.sleep(0.3)
        stream(session, "p-dur", values, list(test.channels), test.fps)
        assert node.wait_idle(30, received=len(values))
        assert_matches_offline(actions, vocab, values)
        sub.undeclare()
    finally:
        node.stop()


def test_bad_input_is_rejected_counted_and_reported(
    synthetic_vocab: Vocabulary, endpoint: str, client, collector
) -> None:  # type: ignore[no-untyped-def]
    test = perform(seed=22).motion
    values = test.values[:600]
    node = start(synthetic_vocab, endpoint)
    try:
        session = client()
        errors = collector()
        sub = session.declare_subscriber(keys.errors(), errors)
        actions = collector()
        sub2 = session.declare_subscriber(keys.actions(performer="good"), actions)
        time.sleep(0.3)
        good = session.declare_publisher(
            keys.frames(performer="good"), congestion_control=zenoh.CongestionControl.BLOCK
        )
        bad = session.declare_publisher(keys.frames(performer="bad"), congestion_control=zenoh.CongestionControl.BLOCK)
        wait_for_match(good)
        lid = layout_id(list(test.channels))

        def frame(seq: int, vals: list[float], performer: str = "good", layout: str = lid) -> bytes:
            return encode(Frame(performer=performer, seq=seq, t=seq / test.fps, values=vals, layout=layout))

        nan_frame = msgpack.packb(
            {
                "v": 2,
                "kind": "frame",
                "performer": "bad",
                "seq": 0,
                "t": 0.0,
                "values": [float("nan")] * 20,
                "layout": lid,
            }
        )
        wrong_schema = msgpack.packb({"hello": "world"})
        bad_inputs = [
            os.urandom(200),
            wrong_schema,
            nan_frame,
            msgpack.packb(
                {
                    "v": 2,
                    "kind": "frame",
                    "performer": "bad",
                    "seq": 1,
                    "t": 0.0,
                    "values": [float("inf")] * 20,
                    "layout": lid,
                }
            ),
            frame(2, [0.0] * 19, "bad"),
            b"\x00" * (200 * 1024),
            frame(3, [0.0] * 20, "bad", layout="nosuchlayout"),
        ]
        sent = 0
        for i, v in enumerate(values):
            good.put(frame(i, v.tolist()))
            sent += 1
            if i % 50 == 25 and i // 50 < len(bad_inputs):
                bad.put(bad_inputs[i // 50])
                sent += 1
            if i == 300:
                good.put(frame(299, values[299].tolist()))  # duplicate
                good.put(frame(100, values[100].tolist()))  # duplicate of an old one
                sent += 2
        assert node.wait_idle(30, received=sent)
        status = node.status()
        for reason in ("malformed", "schema", "non_finite", "channels", "too_large", "layout", "duplicate"):
            assert status.rejected.get(reason, 0) >= 1, (reason, status.rejected)
        assert status.performers["good"]["frames"] == len(values)
        assert status.frames == len(values)  # the duplicates count among the rejections only
        assert_matches_offline(actions, synthetic_vocab, values)  # exactly as without the bad input
        assert errors.wait(lambda items: len(items) >= 8)
        assert all(isinstance(e, ErrorReport) for e in errors.items)
        for p in (good, bad):
            p.undeclare()
        sub.undeclare()
        sub2.undeclare()
    finally:
        node.stop()


def test_dropped_and_reordered_frames(synthetic_vocab: Vocabulary, endpoint: str, client) -> None:  # type: ignore[no-untyped-def]
    test = perform(seed=23).motion
    node = start(synthetic_vocab, endpoint)
    try:
        session = client()
        pub = session.declare_publisher(keys.frames(performer="p"), congestion_control=zenoh.CongestionControl.BLOCK)
        wait_for_match(pub)
        lid = layout_id(list(test.channels))
        order = list(range(400))
        order[10], order[11] = order[11], order[10]  # late by one frame: reordered
        for seq in order:
            if 200 <= seq < 205:  # five frames lost: bridged by the filter
                continue
            pub.put(
                encode(Frame(performer="p", seq=seq, t=seq / test.fps, values=test.values[seq].tolist(), layout=lid))
            )
        pub.undeclare()
        assert node.wait_idle(30, received=395)
        counts = node.status().performers["p"]
        assert counts["frames"] == 395 and counts["bridged"] == 5 and counts["dropped"] == 5
        assert counts.get("rejected_late", 0) == 0
    finally:
        node.stop()


def test_status_queryable_and_sharding(synthetic_vocab: Vocabulary, endpoint: str, client) -> None:  # type: ignore[no-untyped-def]
    node = start(synthetic_vocab, endpoint, instance="s0", shard="0/2")
    try:
        owned = [p for p in (f"p{i}" for i in range(20)) if node.owns(p)]
        assert 3 <= len(owned) <= 17
        # The frames of a batch go by the same shards, and by the performers' key chunk.
        assert [p for p in (f"p{i}" for i in range(20)) if node._takes(p)] == owned
        some = ServiceNode(synthetic_vocab, ServiceSettings(performers="team-$*"), "test")
        assert some._takes("team-a") and not some._takes("solo")
        assert not node.wait_idle(0.3, received=1)  # nothing sent: waiting for a frame times out
        session = client()
        time.sleep(0.3)
        replies = list(session.get(keys.status(instance="s0"), timeout=5.0))
        status = parse(replies[0].ok.payload.to_bytes())
        assert isinstance(status, Status) and status.instance == "s0" and status.vocabulary == "test"
    finally:
        node.stop()


@pytest.mark.mocap
def test_cmu_trial_through_the_service_matches_offline_natively_and_as_joint_states(
    cmu: Path, endpoint: str, client, collector, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    from primitives.data.io import read_motion
    from primitives.data.loading import load_labeled
    from primitives.training.trainer import train

    # Trained on one trial (a quarter of the time of all four), streamed another.
    rows = (cmu / "segments.csv").read_text(encoding="latin-1").splitlines()
    labels = tmp_path / "13_29.csv"
    labels.write_text("\n".join([rows[0], *(r.replace("amc/", f"{cmu}/amc/") for r in rows if "13_29" in r)]) + "\n")
    data = load_labeled(labels)
    vocab = train(data.motions, data.ranges)
    motion = read_motion(cmu / "amc" / "13_30.amc")
    node = start(vocab, endpoint, ros2_joint_states=JOINT_STATE_KEY)
    try:
        session = client()
        actions, ros2 = collector(), collector()
        subs = [
            session.declare_subscriber(keys.actions(performer="cmu"), actions),
            session.declare_subscriber(keys.actions(performer="ros2"), ros2),
        ]
        time.sleep(0.3)
        stream(session, "cmu", motion.values, list(motion.channels), motion.fps)
        assert node.wait_idle(60, received=motion.n_frames)
        assert_matches_offline(actions, vocab, motion.values)
        # The same trial as ROS 2 JointState messages (names <bone>_<dof>, radians, stamps and
        # rmw_zenoh's attachment) on rmw_zenoh's key: the same actions, frame by frame.
        key = rmw_key("/joint_states", JOINT_STATE)
        probe = session.declare_publisher(key)
        wait_for_match(probe)
        probe.undeclare()
        stream_joint_states(session, key, motion.values, list(motion.channels), motion.fps, speed=0, start_seq=0)
        assert node.wait_idle(60, received=2 * motion.n_frames)
        assert_matches_offline(ros2, vocab, motion.values)
        assert node.ingest.rejected == {}
        for sub in subs:
            sub.undeclare()
    finally:
        node.stop()


def _status(session: zenoh.Session, instance: str = "service-0", query: str = "") -> Status:
    replies = list(session.get(keys.status(instance=instance) + (f"?{query}" if query else ""), timeout=5.0))
    assert len(replies) == 1 and replies[0].ok is not None, replies
    payload = replies[0].ok.payload.to_bytes()
    assert len(payload) <= MAX_PAYLOAD  # the project's own codec reads every reply
    status = parse(payload)
    assert isinstance(status, Status)
    return status


def test_many_performers_status_pages_and_refusals(synthetic_vocab: Vocabulary, endpoint: str, client) -> None:  # type: ignore[no-untyped-def]
    vocab = synthetic_vocab
    node = start(vocab, endpoint, max_performers=1200, new_performers_per_s=1e6, status_page=50)
    row = np.zeros(len(vocab.channels)).tolist()
    lid = layout_id(list(vocab.channels))
    try:
        session = client()
        time.sleep(0.3)
        failures: list[BaseException] = []
        answered = [0]
        done = threading.Event()

        def query_loop() -> None:  # status queries while performers come
            while not done.is_set():
                try:
                    _status(session)
                    answered[0] += 1
                except BaseException as error:
                    failures.append(error)

        reader = threading.Thread(target=query_loop)
        reader.start()
        names = [f"p{i:04d}" for i in range(1500)]
        for name in names:
            frame = Frame(performer=name, seq=0, t=0.0, values=row, layout=lid)
            session.put(keys.frames(performer=name), encode(frame), congestion_control=zenoh.CongestionControl.BLOCK)
        assert node.wait_idle(60, received=len(names))
        done.set()
        reader.join()
        assert not failures and answered[0] >= 10
        status = _status(session)
        # 1,200 live; the other 300 refused for capacity, counted and reported.
        assert status.n_performers == 1200 and status.rejected["capacity"] == 300 and status.frames == 1200
        assert len(status.performers) == 50 and status.pages == 24
        seen: list[str] = []
        for page in range(status.pages):
            got = _status(session, query=f"page={page}")
            assert got.page == page
            seen += list(got.performers)
        assert seen == names[:1200]
        one = _status(session, query="performer=p0007")
        assert list(one.performers) == ["p0007"] and one.performers["p0007"]["frames"] == 1
        assert _status(session, query="performer=nobody").performers == {}
        bad = list(session.get(keys.status(instance="service-0") + "?page=x", timeout=5.0))
        assert len(bad) == 1 and bad[0].err is not None
    finally:
        node.stop()


def test_idle_performers_are_evicted_with_their_actions_ended(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, collector
) -> None:
    test = perform(seed=24).motion
    node = start(synthetic_vocab, endpoint, idle_seconds=0.5)
    try:
        session = client()
        actions = collector()
        sub = session.declare_subscriber(keys.actions(performer="p"), actions)
        time.sleep(0.3)
        stream(session, "p", test.values[:300], list(test.channels), test.fps)
        assert node.wait_idle(30, received=300)
        deadline = time.monotonic() + 10
        while node.status().performers_evicted == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        # The open action was ended: as many ends as starts.
        assert actions.wait(lambda got: sum(a.phase == "start" for a in got) == sum(a.phase == "end" for a in got))
        status = node.status()
        assert status.performers_evicted == 1 and status.n_performers == 0 and status.frames == 300
        # The eviction counts, publishes the end, then undeclares: the end can arrive first.
        deadline = time.monotonic() + 10
        while keys.actions(performer="p") in node._publishers and time.monotonic() < deadline:
            time.sleep(0.01)
        assert keys.actions(performer="p") not in node._publishers  # undeclared
        sub.undeclare()
    finally:
        node.stop()


def test_a_filled_layout_table_takes_a_new_client_once_its_filler_is_idle(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client
) -> None:
    """One sender shuffles its channel order under many performer ids until the table is full, then
    stops: a new client with an order of its own is refused, then accepted within ``idle_seconds``."""
    vocab = synthetic_vocab
    node = start(vocab, endpoint, idle_seconds=0.5, max_layouts=4, max_layouts_per_performer=1)
    rng = np.random.default_rng(5)
    row = np.zeros(len(vocab.channels))

    def send(session: zenoh.Session, performer: str, seq: int) -> None:
        order = rng.permutation(len(vocab.channels))
        channels = [vocab.channels[i] for i in order]
        frame = Frame(performer=performer, seq=seq, t=seq / 60.0, values=row[order].tolist(), channels=channels)
        session.put(keys.frames(performer=performer), encode(frame))

    try:
        session = client()
        time.sleep(0.3)
        for i in range(20):
            send(session, f"flood{i % 5}", i // 5)
        assert node.wait_idle(30, received=20)
        assert len(node.ingest.layouts) == 4 and node.status().rejected.get("layout", 0) > 0
        send(session, "newcomer", 0)
        assert node.wait_idle(30, received=21)
        refused = node.status().rejected["layout"]
        assert "newcomer" not in node.ingest.pipelines
        time.sleep(0.5)
        deadline = time.monotonic() + 10
        while any(name.startswith("flood") for name in node.ingest.last_seen) and time.monotonic() < deadline:
            time.sleep(0.05)
        send(session, "newcomer", 1)
        assert node.wait_idle(30, received=22)
        assert node.status().rejected["layout"] == refused and "newcomer" in node.ingest.pipelines
    finally:
        node.stop()


def test_shutdown_with_a_backlog_drains_then_drops_and_counts(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, caplog
) -> None:
    import threading

    test = perform(seed=25).motion
    # 0.1 s drains some hundreds of frames, far fewer than the take's 5,981, however fast the worker.
    node = start(synthetic_vocab, endpoint, drain_seconds=0.1)
    session = client()
    pub = session.declare_publisher(keys.frames(performer="p"), congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for_match(pub)
    lid = layout_id(list(test.channels))
    # The worker is held inside its first frame until the stop begins, so the whole take is
    # queued when it does (without the hold, a fast worker kept up and nothing was left to drop).
    stopper = threading.Thread(target=node.stop)
    with caplog.at_level("WARNING", logger="primitives.service"):
        with node.ingest.lock:
            for seq, values in enumerate(test.values):
                pub.put(encode(Frame(performer="p", seq=seq, t=seq / test.fps, values=values.tolist(), layout=lid)))
            deadline = time.monotonic() + 10
            while node._received < test.n_frames and time.monotonic() < deadline:
                time.sleep(0.01)
            started = time.monotonic()
            stopper.start()
            assert node._stopping.wait(10)
        stopper.join(30)
    assert not stopper.is_alive() and time.monotonic() - started < 10
    status = node.status()
    handled = status.frames + status.rejected.get("shutdown", 0)
    assert status.frames > 0, "the backlog was not drained at all"
    assert status.rejected.get("shutdown", 0) > 0 and handled == test.n_frames, status.rejected
    assert "internal" not in status.rejected
    assert any("dropped" in r.getMessage() for r in caplog.records)


def test_a_fuzz_corpus_is_counted_by_reason_and_changes_nothing(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, collector, caplog
) -> None:
    from collections import Counter

    from clients.fuzz import KINDS, hostile_messages

    test = perform(seed=26).motion
    values = test.values[:600]
    hostile = list(hostile_messages(list(test.channels), 3000, seed=7))
    node = start(synthetic_vocab, endpoint)
    try:
        session = client()
        actions = collector()
        sub = session.declare_subscriber(keys.actions(performer="good"), actions)
        time.sleep(0.3)
        good = session.declare_publisher(
            keys.frames(performer="good"), congestion_control=zenoh.CongestionControl.BLOCK
        )
        wait_for_match(good)
        lid = layout_id(list(test.channels))
        block = zenoh.CongestionControl.BLOCK
        per_frame = len(hostile) // len(values) + 1
        with caplog.at_level("WARNING", logger="primitives.service"):
            for i, row in enumerate(values):
                good.put(encode(Frame(performer="good", seq=i, t=i / test.fps, values=row.tolist(), layout=lid)))
                for bad in hostile[i * per_frame : (i + 1) * per_frame]:
                    session.put(keys.frames(performer=bad.performer), bad.payload, congestion_control=block)
            assert node.wait_idle(60, received=len(values) + len(hostile))
        status = node.status()
        expected = Counter(m.reason for m in hostile)
        assert status.rejected == dict(expected) and len({m.kind for m in hostile}) == len(KINDS)
        assert status.frames == len(values)
        assert not [r for r in caplog.records if r.levelname in ("ERROR", "CRITICAL") or r.exc_info]
        assert_matches_offline(actions, synthetic_vocab, values)  # exactly as without the corpus
        good.undeclare()
        sub.undeclare()
    finally:
        node.stop()


def test_frame_batches_are_taken_frame_by_frame(  # type: ignore[no-untyped-def]
    synthetic_vocab: Vocabulary, endpoint: str, client, collector
) -> None:
    """Two performers' frames, one batch per tick, give each its offline labels; a bad frame of a
    batch is refused alone, and a bad batch as one, each counted by reason."""
    from service.codec import MAX_BATCH_PAYLOAD
    from service.schemas import FrameBatch

    a, b = perform(seed=27).motion, perform(seed=28).motion
    n = 400
    lid = layout_id(list(a.channels))
    node = start(synthetic_vocab, endpoint)
    try:
        session = client()
        got = {name: collector() for name in ("pa", "pb")}
        subs = [session.declare_subscriber(keys.actions(performer=name), got[name]) for name in got]
        pub = session.declare_publisher(keys.frame_batches(), congestion_control=zenoh.CongestionControl.BLOCK)
        wait_for_match(pub)
        bad_frames = 0
        for i in range(n):
            frames = [
                Frame(performer=name, seq=i, t=i / a.fps, values=m.values[i].tolist(), layout=lid)
                for name, m in (("pa", a), ("pb", b))
            ]
            batch = msgpack.unpackb(encode(FrameBatch(frames=frames)))
            if i % 100 == 50:
                # A frame whose values are text: refused alone, its performer's next frames go on.
                batch["frames"].append({**batch["frames"][0], "seq": n + i, "values": "x"})
                bad_frames += 1
            pub.put(msgpack.packb(batch))
        pub.put(b"\xc1 not msgpack")
        pub.put(msgpack.packb({"v": 2, "kind": "frames", "frames": []}))
        pub.put(msgpack.packb({"v": 2, "kind": "frames", "frames": [7, {"performer": "no such$id", "seq": 0}]}))
        pub.put(bytes(MAX_BATCH_PAYLOAD + 1))
        assert node.wait_idle(30, received=2 * n + bad_frames + 5)
        for name, m in (("pa", a), ("pb", b)):
            assert_matches_offline(got[name], synthetic_vocab, m.values[:n])
        status = node.status()
        assert status.frames == 2 * n
        assert status.rejected.get("malformed", 0) == 1 and status.rejected.get("too_large", 0) == 1
        # The empty batch, a batch's frame that is not a map and one whose performer id is not
        # one are refused before parsing, the text values by the frame's schema.
        assert status.rejected.get("schema", 0) == 3 + bad_frames, status.rejected
        assert "internal" not in status.rejected
        for sub in subs:
            sub.undeclare()
        pub.undeclare()
    finally:
        node.stop()


def test_frames_put_just_before_the_stop_still_count(synthetic_vocab: Vocabulary, endpoint: str, client) -> None:  # type: ignore[no-untyped-def]
    """The stop begins before the frames put just before it have begun to arrive: they are
    counted all the same (taken or refused as ``shutdown``), not lost with the subscribers."""
    test = perform(seed=26).motion
    node = start(synthetic_vocab, endpoint)
    session = client()
    pub = session.declare_publisher(keys.frame_batches(), congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for_match(pub)
    lid = layout_id(list(test.channels))
    sent = 200
    frames = [
        Frame(performer="p", seq=seq, t=seq / test.fps, values=values.tolist(), layout=lid)
        for seq, values in enumerate(test.values[:sent])
    ]
    pub.put(encode(FrameBatch(frames=frames)))
    node.stop()  # at once: the batch has most likely not arrived yet
    status = node.status()
    assert status.frames + sum(status.rejected.values()) == sent, (status.frames, status.rejected)
