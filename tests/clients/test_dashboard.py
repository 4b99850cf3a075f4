"""The dashboard: its bounded state, its HTTP side over a real service, and the page in a real browser."""

from __future__ import annotations

import json
import shutil
import threading
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import zenoh

from clients.dashboard import DashboardServer, parse_http
from clients.dashboard.poses import BONES, StickFigures
from clients.dashboard.state import DashboardState
from clients.stream import stream_motion
from models.adonis import JOINTS
from primitives.data.synthetic import perform
from primitives.errors import PrimitivesError
from primitives.recognize.whole import recognize
from primitives.vocab.vocabulary import Vocabulary, base_label
from service import keys
from service.node import ServiceNode
from service.schemas import ActionEvent, Frame, RobotState, layout_id
from service.settings import ServiceSettings
from service.zconfig import zenoh_config
from tests.service.conftest import free_port

CHROMIUM = Path("/usr/bin/chromium")


def _action(performer: str, phase: str, label: str, seq: int = 0) -> ActionEvent:
    return ActionEvent(performer=performer, phase=phase, label=label, unit=0, confidence=0.5, start=0.0, seq=seq)


def test_the_state_keeps_the_current_action_a_bounded_timeline_and_few_performers() -> None:
    state = DashboardState(history_seconds=10.0, max_performers=2)
    state.action(_action("ann", "start", "wave"), now=0.0)
    state.action(_action("ann", "start", "punch"), now=4.0)  # ends wave
    state.action(_action("ann", "start", "unknown"), now=8.0)
    view = state.snapshot(now=9.0)["performers"][0]
    assert view["action"] == "unknown" and view["unknown"] and view["since_s"] == 1.0
    assert [s["label"] for s in view["timeline"]] == ["wave", "punch", "unknown"]
    assert view["timeline"][0]["from_s"] == -9.0 and view["timeline"][0]["to_s"] == -5.0
    later = state.snapshot(now=15.0)["performers"][0]  # wave ended 11 s ago: gone
    assert [s["label"] for s in later["timeline"]] == ["punch", "unknown"]
    state.action(_action("ann", "end", "unknown"), now=15.5)
    assert state.snapshot(now=16.0)["performers"][0]["action"] is None
    for name in ("bob", "cy"):  # the least recently heard goes beyond two
        state.action(_action(name, "start", "wave"), now=20.0)
    assert [p["performer"] for p in state.snapshot(now=21.0)["performers"]] == ["cy", "bob"]


def test_a_revision_of_the_action_in_progress_is_no_end_and_another_label_opens_a_span() -> None:
    state = DashboardState(history_seconds=10.0, max_performers=2)
    state.action(_action("ann", "start", "wave"), now=0.0)
    state.action(_action("ann", "revise", "wave"), now=1.0)  # the same action, placed elsewhere
    state.action(_action("bob", "start", "wave#2"), now=1.0)
    state.action(_action("bob", "revise", "wave"), now=1.0)  # a revision names the label, not the unit
    views = {p["performer"]: p for p in state.snapshot(now=1.5)["performers"]}
    assert views["ann"]["action"] == "wave" and views["bob"]["action"] == "wave#2"
    assert len(views["ann"]["timeline"]) == len(views["bob"]["timeline"]) == 1
    state.action(_action("ann", "revise", "punch"), now=2.0)  # the flicker was another action
    view = next(p for p in state.snapshot(now=2.5)["performers"] if p["performer"] == "ann")
    assert view["action"] == "punch" and [s["label"] for s in view["timeline"]] == ["wave", "punch"]


def test_frames_teach_their_layout_and_only_the_newest_is_kept() -> None:
    state = DashboardState()
    channels = ["waist rx", "waist ry"]
    named = Frame(performer="ann", seq=0, t=0.0, values=[1.0, 2.0], channels=channels)
    by_id = Frame(performer="ann", seq=1, t=0.1, values=[3.0, 4.0], layout=layout_id(channels))
    state.frame(by_id, now=0.0)
    assert state.channels(by_id) is None  # not learnt yet
    state.frame(named, now=0.1)
    state.frame(by_id, now=0.2)
    view = state.performers()[0]
    assert view.frame == by_id and view.frames == 3 and state.channels(by_id) == channels
    state.bad_message("frame")
    state.service_status(None, now=1.0, error="the service does not answer its status query")
    snap = state.snapshot(now=1.0)
    assert snap["malformed"] == {"frame": 1} and not snap["service"]["reachable"]
    with pytest.raises(ValueError, match="history_seconds must be > 0"):
        DashboardState(history_seconds=0)


def test_stick_figures_follow_the_joints() -> None:
    figures = StickFigures()
    rest = figures.robot([0.0] * len(JOINTS))
    assert rest is not None and {a for bone in BONES for a in bone} <= set(rest)
    assert rest["lhand"][1] < rest["lshoulder"][1]  # arms hang at rest
    raised = np.zeros(len(JOINTS))
    raised[[j.channel for j in JOINTS].index("lshoulder rz")] = 170.0  # abduction: the arm overhead
    up = figures.robot(raised)
    assert up is not None and up["lhand"][1] > up["lshoulder"][1] and up["rhand"] == rest["rhand"]
    assert figures.robot([0.0] * 3) is None
    assert figures.performer(["nonsense rx"], [0.0]) is None
    same = figures.performer([j.channel for j in JOINTS], list(raised))
    assert same == up


def test_http_must_name_host_and_port() -> None:
    assert parse_http("127.0.0.1:8050") == ("127.0.0.1", 8050) and parse_http("[::1]:0") == ("::1", 0)
    with pytest.raises(PrimitivesError, match="--http must be HOST:PORT"):
        parse_http("8050")


def _get_json(url: str) -> dict[str, object]:
    with urllib.request.urlopen(url, timeout=5) as response:
        return json.loads(response.read())


def _wait(predicate, timeout: float = 20.0) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


@pytest.fixture
def live(synthetic_vocab: Vocabulary) -> Iterator[tuple[ServiceNode, DashboardServer, zenoh.Session, str]]:
    """A real service listening on loopback, a dashboard on its own session, a client session."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    node = ServiceNode(synthetic_vocab, ServiceSettings(listen=[endpoint], instance="s0"), "test").start()
    sessions = [zenoh.open(zenoh_config("peer", connect=[endpoint])) for _ in range(2)]
    server = DashboardServer(sessions[0], port=0, rate=20.0).start()
    try:
        yield node, server, sessions[1], endpoint
    finally:
        server.stop()
        for session in sessions:
            session.close()
        node.stop()


def test_the_api_shows_a_streamed_performer_and_what_is_wrong(  # type: ignore[no-untyped-def]
    live, synthetic_vocab: Vocabulary
) -> None:
    node, server, client, _ = live
    motion = perform(seed=31).motion
    values = motion.values[: int(4 * motion.fps)]
    time.sleep(0.5)
    stream_motion(client, "p1", values, list(motion.channels), motion.fps, speed=0)
    assert node.wait_idle(30, received=len(values))
    robot = RobotState(robot="adonis", t=0.0, positions=[0.0] * len(JOINTS), tracking_error_deg=0.1)
    from service.codec import encode

    client.put(keys.robot_state(robot="adonis"), encode(robot))
    client.put(keys.actions(performer="p1"), b"\xc1 not msgpack")
    url = server.url + "api/state"
    assert _wait(lambda: _get_json(url)["service"].get("frames") == len(values) and _get_json(url)["robots"])  # type: ignore[union-attr]
    state = _get_json(url)
    performer = state["performers"][0]  # type: ignore[index]
    expected = recognize(synthetic_vocab, values).runs(onset=False)[-1].label
    assert performer["performer"] == "p1" and base_label(performer["action"]) == expected and performer["pose"]
    assert state["robots"][0]["pose"] and state["malformed"] == {"action": 1}  # type: ignore[index]
    assert state["service"]["reachable"] and state["service"]["frames_per_s"] is not None  # type: ignore[index]
    # The dashboard listens to no robot's commands, so the service builds none for it.
    counts = node.status().performers["p1"]
    assert counts["commands"] == 0 and counts["commands_unheard"] > 0
    page = urllib.request.urlopen(server.url, timeout=5).read().decode()
    assert "static/app.js" in page and "cdn" not in page.lower()
    assert urllib.request.urlopen(server.url + "static/app.js", timeout=5).status == 200


def test_performers_streamed_in_batches_get_their_poses(live, synthetic_vocab: Vocabulary) -> None:  # type: ignore[no-untyped-def]
    node, server, client, _ = live
    from service.codec import encode
    from service.schemas import FrameBatch

    channels = list(synthetic_vocab.channels)
    lid = layout_id(channels)
    motion = perform(seed=31).motion
    # The frames name only their layout id: the vocabulary's, which the status names.
    assert _wait(lambda: server.state.status is not None and server.state.status.channels == channels)
    time.sleep(0.5)
    for i in range(30):
        frames = [
            Frame(performer=name, seq=i, t=i / motion.fps, values=list(motion.values[i + k]), layout=lid)
            for k, name in enumerate(("b1", "b2"))
        ]
        client.put(keys.frame_batches(), encode(FrameBatch(frames=frames)))
        time.sleep(1 / motion.fps)
    assert node.wait_idle(30, received=60)
    url = server.url + "api/state"
    assert _wait(lambda: {p["performer"] for p in _get_json(url)["performers"] if p["pose"]} >= {"b1", "b2"})  # type: ignore[index]
    client.put(keys.frame_batches(), b"\xc1 not msgpack")
    assert _wait(lambda: _get_json(url)["malformed"].get("frame_batch") == 1)  # type: ignore[union-attr]


def test_the_dashboard_says_when_the_service_is_gone_and_recovers(synthetic_vocab: Vocabulary) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    nodes = [ServiceNode(synthetic_vocab, ServiceSettings(listen=[endpoint], instance="s0"), "test").start()]
    try:
        with (
            zenoh.open(zenoh_config("peer", connect=[endpoint])) as session,
            DashboardServer(session, port=0) as server,
        ):
            url = server.url + "api/state"
            assert server.start() is server and server.url + "api/state" == url  # started once only
            assert _wait(lambda: _get_json(url)["service"]["reachable"])  # type: ignore[index]
            nodes[0].stop()
            assert _wait(lambda: not _get_json(url)["service"]["reachable"])  # type: ignore[index]
            assert _get_json(url)["service"]["problem"]  # type: ignore[index]
            nodes.append(ServiceNode(synthetic_vocab, ServiceSettings(listen=[endpoint], instance="s1"), "t").start())
            assert _wait(lambda: _get_json(url)["service"].get("instance") == "s1", timeout=30)  # type: ignore[union-attr]
    finally:
        for node in nodes:
            node.stop()


def test_a_browser_that_stops_reading_is_dropped_and_the_rest_go_on(live) -> None:  # type: ignore[no-untyped-def]
    _, server, _, _ = live
    host, port = server.url.split("//")[1].rstrip("/").split(":")
    import socket

    stalled = socket.socket()
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connecting: the window it offers
    stalled.connect((host, int(port)))
    stalled.sendall(b"GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n")  # and never reads
    try:
        assert _wait(lambda: server.app.dropped >= 1, timeout=60)
        assert _get_json(server.url + "api/state")["dashboard"]["dropped_streams"] >= 1  # type: ignore[index]
    finally:
        stalled.close()


@pytest.mark.browser
def test_the_page_shows_the_actions_in_order_in_a_real_browser(  # type: ignore[no-untyped-def]
    live, synthetic_vocab: Vocabulary, tmp_path: Path
) -> None:
    if not CHROMIUM.exists():
        pytest.skip(f"no browser at {CHROMIUM} (apt-get install chromium chromium-driver; .ci/run does)")
    playwright = pytest.importorskip(
        "playwright.sync_api", reason="playwright drives the browser (pip install -e '.[test]')"
    )
    _, server, client, _ = live
    motion = perform(seed=32).motion
    values = motion.values[: int(12 * motion.fps)]
    expected = [r.label for r in recognize(synthetic_vocab, values).runs(onset=False)]
    seen: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM),
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update"],
        )
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(server.url)
            streamer = threading.Thread(
                target=stream_motion, args=(client, "p1", values, list(motion.channels), motion.fps), daemon=True
            )
            streamer.start()
            action = page.locator('[data-performer="p1"] [data-role="action"]')
            while streamer.is_alive():
                if action.count():
                    text = base_label(action.first.text_content() or "")
                    if text and text != "-" and (not seen or seen[-1] != text):
                        seen.append(text)
                time.sleep(0.05)
            streamer.join()
            shot = tmp_path / "dashboard.png"
            page.screenshot(path=str(shot))
        finally:
            browser.close()
    # Every label the page showed came in the recognizer's order, and most of its actions were seen.
    position = 0
    for label in seen:
        assert label in expected[position:], (seen, expected)
        position = expected.index(label, position)
    assert len(seen) >= 3 and len(set(seen)) >= 2
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.std() > 10 and shot.stat().st_size > 10_000  # not blank
    shutil.copy(shot, tmp_path / "kept.png")
