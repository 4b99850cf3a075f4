"""Transport security with the project's Zenoh configuration files: mutual TLS, authentication, access control.

Everything is real: certificates made at run time by ``trustme``, a Zenoh router in this process
with the configuration file a deployment would use (``--zenoh-config``), clients connecting over
loopback. What a deployment must configure is the README's "Security" section.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from primitives.errors import PrimitivesError
from service import keys
from service.codec import encode
from service.schemas import Frame
from service.settings import ZenohSettings
from service.zconfig import config_of, open_session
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


def test_the_shipped_access_control_lets_each_role_do_its_job_only(
    tmp_path: Path, sessions: list[zenoh.Session]
) -> None:
    """``deploy/zenoh``, as compose runs it: each role's file, its endpoint given by a flag over the file."""
    from service.zconfig import insert_setting, load_config_file

    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    users = tmp_path / "users.txt"
    users.write_text((DEPLOY / "users.example.txt").read_text())
    router = load_config_file(DEPLOY / "router.json5")
    insert_setting(router, "listen/endpoints", [endpoint])
    insert_setting(router, "transport/auth/usrpwd/dictionary_file", str(users))
    sessions.append(open_session(router))
    role: dict[str, zenoh.Session] = {}
    for name in ("service", "performer", "robot", "watcher"):
        settings = ZenohSettings(zenoh_config=DEPLOY / f"{name}.json5", connect=[endpoint])
        role[name] = open_session(config_of(settings))
        sessions.append(role[name])
    frames, actions, commands, state = (
        keys.frames(performer="p1"),
        keys.actions(performer="p1"),
        keys.commands(robot="adonis"),
        keys.robot_state(robot="adonis"),
    )
    assert _delivered(role["performer"], role["service"], frames)
    assert _delivered(role["service"], role["watcher"], actions)
    assert _delivered(role["service"], role["robot"], commands)
    assert _delivered(role["robot"], role["watcher"], state)
    assert not _delivered(role["performer"], role["watcher"], actions)  # no forged events
    assert not _delivered(role["watcher"], role["robot"], commands)  # no forged commands
    assert not _delivered(role["performer"], role["robot"], commands)
    queryable = role["service"].declare_queryable(keys.status(instance="s0"), lambda q: q.reply(q.key_expr, b"ok"))
    time.sleep(0.5)
    asked = [r for r in role["watcher"].get(keys.status(instance="s0"), timeout=2.0) if r.ok is not None]
    refused = [r for r in role["performer"].get(keys.status(instance="s0"), timeout=2.0) if r.ok is not None]
    queryable.undeclare()
    assert len(asked) == 1 and not refused
