"""Transport security with the project's Zenoh configuration files: mutual TLS, authentication, access control.

Everything is real: certificates made at run time by ``trustme``, a Zenoh router in this process
with the configuration file a deployment would use (``--zenoh-config``), clients connecting over
loopback. What a deployment must configure is the README's "Security" section.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from primitives.errors import PrimitivesError
from service import keys
from service.codec import encode
from service.schemas import Frame
from service.settings import ZenohSettings
from service.zconfig import config_of, insert_setting, load_config_file, open_session
from tests.service.conftest import Collector, free_port

trustme = pytest.importorskip("trustme", reason="trustme makes the test certificates (pip install -e '.[test]')")


def _write(path: Path, config: dict[str, object]) -> Path:
    path.write_text(json.dumps(config, indent=2))
    return path


@pytest.fixture
def certificates(tmp_path: Path) -> dict[str, str]:
    ca = trustme.CA()
    files = {"ca": tmp_path / "ca.pem"}
    ca.cert_pem.write_to_path(str(files["ca"]))
    for name, identity in (("router", "localhost"), ("client", "performer-1")):
        cert = ca.issue_cert(identity)
        files[f"{name}_key"] = tmp_path / f"{name}-key.pem"
        files[f"{name}_cert"] = tmp_path / f"{name}-cert.pem"
        cert.private_key_pem.write_to_path(str(files[f"{name}_key"]))
        cert.cert_chain_pems[0].write_to_path(str(files[f"{name}_cert"]))
    return {k: str(v) for k, v in files.items()}


@pytest.fixture
def sessions() -> Iterator[list[zenoh.Session]]:
    opened: list[zenoh.Session] = []
    yield opened
    for session in reversed(opened):
        session.close()


def _client(tmp_path: Path, name: str, endpoint: str, extra: dict[str, object]) -> ZenohSettings:
    config = {"mode": "client", "connect": {"endpoints": [endpoint], "timeout_ms": 2000}, **extra}
    config.setdefault("scouting", {"multicast": {"enabled": False}})
    return ZenohSettings(zenoh_config=_write(tmp_path / f"{name}.json5", config))


def _delivered(publisher: zenoh.Session, subscriber: zenoh.Session, key: str) -> bool:
    got = Collector()
    sub = subscriber.declare_subscriber(key, got)
    time.sleep(0.5)
    frame = Frame(performer="p1", seq=0, t=0.0, values=[1.0])
    publisher.put(key, encode(frame))
    arrived = got.wait(lambda items: len(items) >= 1, timeout=2.0)
    sub.undeclare()
    return arrived


def test_mutual_tls_admits_only_clients_with_a_certificate_of_the_ca(
    tmp_path: Path, certificates: dict[str, str], sessions: list[zenoh.Session]
) -> None:
    port = free_port()
    router_config = {
        "mode": "router",
        "listen": {"endpoints": [f"tls/localhost:{port}"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate": certificates["ca"],
                    "listen_private_key": certificates["router_key"],
                    "listen_certificate": certificates["router_cert"],
                    "enable_mtls": True,
                }
            }
        },
    }
    router = ZenohSettings(zenoh_config=_write(tmp_path / "router.json5", router_config))
    sessions.append(open_session(config_of(router)))
    endpoint = f"tls/localhost:{port}"
    with_cert = {
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate": certificates["ca"],
                    "connect_private_key": certificates["client_key"],
                    "connect_certificate": certificates["client_cert"],
                    "enable_mtls": True,  # the client sends its certificate only when told to
                }
            }
        }
    }
    a = open_session(config_of(_client(tmp_path, "a", endpoint, with_cert)))
    sessions.append(a)
    b = open_session(config_of(_client(tmp_path, "b", endpoint, with_cert)))
    sessions.append(b)
    assert _delivered(a, b, keys.frames(performer="p1"))
    # No CA: the router's certificate is not trusted. The CA but no certificate: mTLS refuses.
    ca_only = {"transport": {"link": {"tls": {"root_ca_certificate": certificates["ca"], "enable_mtls": True}}}}
    for name, extra in (("no-ca", {}), ("no-cert", ca_only)):
        with pytest.raises(PrimitivesError, match="cannot open a Zenoh session"):
            sessions.append(open_session(config_of(_client(tmp_path, name, endpoint, extra))))


def test_passwords_and_access_control_keep_performers_to_their_frames(
    tmp_path: Path, sessions: list[zenoh.Session]
) -> None:
    port = free_port()
    users = tmp_path / "users.txt"
    users.write_text("service:service-secret\nperformer:performer-secret\n")
    router_config = {
        "mode": "router",
        "listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": str(users)}}},
        "access_control": {
            "enabled": True,
            "default_permission": "deny",
            "rules": [
                {
                    "id": "frames in",
                    "permission": "allow",
                    "flows": ["ingress", "egress"],
                    "messages": ["put", "declare_subscriber"],
                    "key_exprs": [keys.frames()],
                },
                {
                    "id": "service out",
                    "permission": "allow",
                    "flows": ["ingress", "egress"],
                    "messages": ["put", "declare_subscriber", "query", "declare_queryable", "reply"],
                    "key_exprs": ["primitives/**"],
                },
            ],
            "subjects": [
                {"id": "performers", "usernames": ["performer"]},
                {"id": "services", "usernames": ["service"]},
            ],
            "policies": [
                {"id": "performers", "rules": ["frames in"], "subjects": ["performers"]},
                {"id": "services", "rules": ["service out"], "subjects": ["services"]},
            ],
        },
    }
    router = ZenohSettings(zenoh_config=_write(tmp_path / "router.json5", router_config))
    sessions.append(open_session(config_of(router)))
    endpoint = f"tcp/127.0.0.1:{port}"

    def login(user: str, password: str) -> ZenohSettings:
        extra = {"transport": {"auth": {"usrpwd": {"user": user, "password": password}}}}
        return _client(tmp_path, f"{user}-{password}", endpoint, extra)

    service = open_session(config_of(login("service", "service-secret")))
    sessions.append(service)
    watcher = open_session(config_of(login("service", "service-secret")))
    sessions.append(watcher)
    performer = open_session(config_of(login("performer", "performer-secret")))
    sessions.append(performer)
    assert _delivered(performer, service, keys.frames(performer="p1"))  # its own frames: allowed
    assert _delivered(service, watcher, keys.actions(performer="p1"))  # the service's events: allowed
    # A performer may not forge the service's events or the robot's commands.
    assert not _delivered(performer, service, keys.actions(performer="p1"))
    assert not _delivered(performer, service, keys.commands(robot="adonis"))
    with pytest.raises(PrimitivesError, match="cannot open a Zenoh session"):
        sessions.append(open_session(config_of(login("performer", "wrong"))))


DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"

#: Every key kind the service uses, with a second identity where keys carry one (bob, castor).
MATRIX_KEYS = {
    "frames/alice": keys.frames(performer="alice"),
    "frames/bob": keys.frames(performer="bob"),
    "batches": keys.frame_batches(),
    "actions/alice": keys.actions(performer="alice"),
    "behaviors/alice": keys.behaviors(performer="alice"),
    "commands/adonis": keys.commands(robot="adonis"),
    "commands/castor": keys.commands(robot="castor"),
    "state/adonis": keys.robot_state(robot="adonis"),
    "state/castor": keys.robot_state(robot="castor"),
    "errors": keys.errors(),
    "status": keys.status(instance="s0"),
}
_EVERY_KEY = frozenset(MATRIX_KEYS)
#: The cells ``deploy/zenoh/router.json5`` allows, per operation and login; every other is refused.
#: put: the login's put reaches the router. subscribe: the login's subscriber receives a put.
#: query: the login's query is answered. answer: the login's queryable answers a query.
ALLOWED: dict[str, dict[str, frozenset[str]]] = {
    "put": {
        "service": frozenset({"actions/alice", "behaviors/alice", "commands/adonis", "commands/castor", "errors"}),
        "alice": frozenset({"frames/alice"}),
        "bob": frozenset({"frames/bob"}),
        "capture": frozenset({"frames/alice", "frames/bob", "batches"}),
        "adonis": frozenset({"state/adonis"}),
    },
    "subscribe": {
        "service": frozenset({"frames/alice", "frames/bob", "batches"}),
        "watcher": _EVERY_KEY,
        "dashboard": _EVERY_KEY,
        "adonis": frozenset({"commands/adonis", "frames/alice", "frames/bob", "actions/alice"}),
    },
    "query": {"watcher": _EVERY_KEY, "dashboard": _EVERY_KEY},
    "answer": {"service": frozenset({"status"})},
}


def _shipped_router(tmp_path: Path) -> tuple[zenoh.Config, str, dict[str, str]]:
    """``deploy/zenoh/router.json5`` as compose runs it, on a free loopback port."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    text = (DEPLOY / "users.example.txt").read_text()
    users = dict(line.split(":", 1) for line in text.split())
    (tmp_path / "users.txt").write_text(text)
    router = load_config_file(DEPLOY / "router.json5")
    insert_setting(router, "listen/endpoints", [endpoint])
    insert_setting(router, "transport/auth/usrpwd/dictionary_file", str(tmp_path / "users.txt"))
    return router, endpoint, users


def _login(endpoint: str, user: str, password: str) -> zenoh.Config:
    config = load_config_file(DEPLOY / "service.json5")
    insert_setting(config, "connect/endpoints", [endpoint])
    insert_setting(config, "transport/auth/usrpwd/user", user)
    insert_setting(config, "transport/auth/usrpwd/password", password)
    return config


def _observe(router: zenoh.Session, role: dict[str, zenoh.Session]) -> set[tuple[str, str, str]]:
    """Every (operation, login, key) cell that went through, the router's own session the other side.

    The router's session is not subject to its access control, so it sees what a login's traffic
    reaches (put, answer) and its puts and replies go wherever the login may receive them.
    """
    names = {expr: name for name, expr in MATRIX_KEYS.items()}
    seen: set[tuple[str, str, str]] = set()
    lock = threading.Lock()

    def record(cell: tuple[str, str, str]) -> None:
        with lock:
            seen.add(cell)

    def subscribed(login: str, name: str) -> Callable[[zenoh.Sample], None]:
        # A session delivers its own puts to its own subscribers: count only the router's.
        return lambda s: record(("subscribe", login, name)) if s.payload.to_bytes() == b"router" else None

    def answering(login: str) -> Callable[[zenoh.Query], None]:
        return lambda q: q.reply(q.key_expr, login.encode())

    declared: list[Any] = [
        router.declare_subscriber(
            "primitives/**", lambda s: record(("put", s.payload.to_bytes().decode(), names[str(s.key_expr)]))
        ),
        router.declare_queryable("primitives/**", lambda q: q.reply(q.key_expr, b"router")),
    ]
    for login, session in role.items():
        for name, expr in MATRIX_KEYS.items():
            declared.append(session.declare_subscriber(expr, subscribed(login, name)))
            declared.append(session.declare_queryable(expr, answering(login)))
    time.sleep(1.0)  # declarations reach the router
    every = zenoh.ConsolidationMode.NONE
    for login, session in role.items():
        for expr in MATRIX_KEYS.values():
            session.put(expr, login.encode())
    for expr in MATRIX_KEYS.values():
        router.put(expr, b"router")
    asked = [
        (login, name, session.get(expr, consolidation=every, timeout=2.0))
        for login, session in role.items()
        for name, expr in MATRIX_KEYS.items()
    ]
    answered = [
        (name, router.get(expr, target=zenoh.QueryTarget.ALL, consolidation=every, timeout=2.0))
        for name, expr in MATRIX_KEYS.items()
    ]
    for login, name, replies in asked:
        if any(r.ok is not None and r.ok.payload.to_bytes() == b"router" for r in replies):
            record(("query", login, name))
    for name, replies in answered:
        for reply in replies:
            if reply.ok is not None:
                record(("answer", reply.ok.payload.to_bytes().decode(), name))
    time.sleep(0.5)
    for declaration in declared:
        declaration.undeclare()
    return seen


def test_the_shipped_access_control_allows_each_login_exactly_its_cells(
    tmp_path: Path, sessions: list[zenoh.Session]
) -> None:
    """Every login of ``deploy/zenoh`` against every key and operation: robot against robot and
    performer against performer included, so a robot forges no command and no frame."""
    router_config, endpoint, users = _shipped_router(tmp_path)
    router = open_session(router_config)
    sessions.append(router)
    role: dict[str, zenoh.Session] = {}
    for user, password in users.items():
        role[user] = open_session(_login(endpoint, user, password))
        sessions.append(role[user])
    assert set(role) == {"service", "watcher", "dashboard", "alice", "bob", "capture", "adonis"}
    seen = _observe(router, role)
    for operation, allowed in ALLOWED.items():
        for login in role:
            got = {name for (op, who, name) in seen if op == operation and who == login}
            assert got == allowed.get(login, frozenset()), (operation, login)


def test_the_shipped_logins_do_their_jobs_through_publishers(tmp_path: Path, sessions: list[zenoh.Session]) -> None:
    """Each login's own file, as compose runs it; publishers send only to subscriptions they are shown."""
    router_config, endpoint, _ = _shipped_router(tmp_path)
    sessions.append(open_session(router_config))
    role: dict[str, zenoh.Session] = {}
    for name in ("service", "performer", "robot", "watcher", "dashboard"):
        settings = ZenohSettings(zenoh_config=DEPLOY / f"{name}.json5", connect=[endpoint])
        role[name] = open_session(config_of(settings))
        sessions.append(role[name])

    def published(publisher: zenoh.Session, key: str, subscriber: zenoh.Session, pattern: str) -> bool:
        got = Collector()
        sub = subscriber.declare_subscriber(pattern, got)
        pub = publisher.declare_publisher(key)
        time.sleep(0.5)
        pub.put(encode(Frame(performer="alice", seq=0, t=0.0, values=[1.0])))
        arrived = got.wait(lambda items: len(items) >= 1, timeout=2.0)
        pub.undeclare()
        sub.undeclare()
        return arrived

    assert published(role["performer"], keys.frames(performer="alice"), role["service"], keys.frames())
    assert not published(role["performer"], keys.frames(performer="bob"), role["service"], keys.frames())
    assert published(role["service"], keys.actions(performer="alice"), role["dashboard"], keys.actions())
    assert published(role["service"], keys.commands(robot="adonis"), role["robot"], keys.commands(robot="adonis"))
    assert published(role["robot"], keys.robot_state(robot="adonis"), role["watcher"], keys.robot_state())
    assert not published(role["robot"], keys.robot_state(robot="castor"), role["watcher"], keys.robot_state())
    assert not published(role["robot"], keys.commands(robot="castor"), role["service"], keys.commands())
    assert not published(role["robot"], keys.frames(performer="alice"), role["service"], keys.frames())
    assert not published(role["watcher"], keys.commands(robot="adonis"), role["robot"], keys.commands(robot="adonis"))
