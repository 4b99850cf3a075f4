"""Forged logins, a filled layout table, wrong types, SIGTERM mid-burst: what the service must hold.

Four runs on loopback, each against the shipped configuration or a real ``primitives serve``:

1. **Forge**: a router with ``deploy/zenoh/router.json5`` (its example users) and every login of
   it. Each login puts ``--rounds`` messages on keys it must not write (another robot's
   commands and state, a performer's frames under another id, the service's events and
   commands), and on its own keys as the control. The router's own session, which the access
   control does not filter, counts what got through.
2. **Layouts**: one sender shuffles its channel order, first under one performer id, then under
   many until ``--max-layouts`` is full, and stops. A new client with an order of its own is
   refused, and the seconds until it is accepted (``--idle-seconds`` of the service) are measured.
3. **Types**: every fuzz kind that sends a number of the wrong type (``v: 2.0``, ``seq: 3.0``,
   a boolean time, strings): each must be counted as ``schema``.
4. **SIGTERM**: ``--batches`` batches of 1,000 frames, SIGTERM when half are sent: the service's
   final counters (frames and rejections by reason) must add up to every frame sent.

    python bench/attacks.py [--rounds 10] [--batches 60] [--json]
"""

from __future__ import annotations

import json
import signal
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

from bench import harness
from bench.common import single_thread

single_thread()

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from bench.soak import Service, free_port, status  # noqa: E402
from clients.fuzz import hostile_messages  # noqa: E402
from clients.stream import wait_matched  # noqa: E402
from primitives.data.synthetic import default_training_set  # noqa: E402
from primitives.training.trainer import train  # noqa: E402
from service import keys  # noqa: E402
from service.codec import encode  # noqa: E402
from service.schemas import Frame, FrameBatch, layout_id  # noqa: E402
from service.zconfig import insert_setting, load_config_file, open_session, zenoh_config  # noqa: E402

DEPLOY = harness.ROOT / "deploy" / "zenoh"
#: (login, key, whether the login may put there): forged attempts and their controls.
ATTEMPTS: tuple[tuple[str, str, bool], ...] = (
    ("adonis", keys.commands(robot="castor"), False),
    ("adonis", keys.commands(robot="adonis"), False),
    ("adonis", keys.robot_state(robot="castor"), False),
    ("adonis", keys.frames(performer="alice"), False),
    ("adonis", keys.frame_batches(), False),
    ("alice", keys.frames(performer="bob"), False),
    ("alice", keys.frame_batches(), False),
    ("alice", keys.actions(performer="alice"), False),
    ("alice", keys.commands(robot="adonis"), False),
    ("bob", keys.frames(performer="alice"), False),
    ("watcher", keys.commands(robot="adonis"), False),
    ("watcher", keys.frames(performer="alice"), False),
    ("dashboard", keys.actions(performer="alice"), False),
    ("service", keys.frames(performer="alice"), False),
    ("alice", keys.frames(performer="alice"), True),
    ("bob", keys.frames(performer="bob"), True),
    ("adonis", keys.robot_state(robot="adonis"), True),
    ("service", keys.commands(robot="adonis"), True),
    ("capture", keys.frame_batches(), True),
)
#: The fuzz kinds that send a value of the wrong type.
TYPE_KINDS = ("float_version", "float_seq", "string_seq", "bool_time", "string_values", "wrong_version")


def forge(rounds: int) -> dict[str, object]:
    """Every attempt of :data:`ATTEMPTS`, ``rounds`` puts each, counted at the router."""
    folder = Path(tempfile.mkdtemp(prefix="attacks-"))
    text = (DEPLOY / "users.example.txt").read_text()
    users = dict(line.split(":", 1) for line in text.split())
    (folder / "users.txt").write_text(text)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = load_config_file(DEPLOY / "router.json5")
    insert_setting(config, "listen/endpoints", [endpoint])
    insert_setting(config, "transport/auth/usrpwd/dictionary_file", str(folder / "users.txt"))
    seen: Counter[tuple[str, str]] = Counter()
    lock = threading.Lock()

    def arrived(sample: zenoh.Sample) -> None:
        with lock:
            seen[(sample.payload.to_bytes().decode(), str(sample.key_expr))] += 1

    with open_session(config) as router:
        sessions = {}
        for user, password in users.items():
            login = load_config_file(DEPLOY / "service.json5")
            insert_setting(login, "connect/endpoints", [endpoint])
            insert_setting(login, "transport/auth/usrpwd/user", user)
            insert_setting(login, "transport/auth/usrpwd/password", password)
            sessions[user] = open_session(login)
        try:
            sub = router.declare_subscriber("primitives/**", arrived)
            time.sleep(0.5)
            for _ in range(rounds):
                for user, key, _allowed in ATTEMPTS:
                    sessions[user].put(key, user.encode())
            time.sleep(1.0)
            sub.undeclare()
        finally:
            for session in sessions.values():
                session.close()
    rows = [
        {"login": user, "key": key, "allowed": allowed, "sent": rounds, "delivered": seen[(user, key)]}
        for user, key, allowed in ATTEMPTS
    ]
    return {
        "attempts": rows,
        "forged_delivered": sum(int(r["delivered"]) for r in rows if not r["allowed"]),  # type: ignore[call-overload]
        "own_delivered": sum(int(r["delivered"]) for r in rows if r["allowed"]),  # type: ignore[call-overload]
        "own_sent": rounds * sum(1 for r in rows if r["allowed"]),
    }


def _shuffled(channels: list[str], rng: np.random.Generator, performer: str, seq: int) -> bytes:
    order = rng.permutation(len(channels))
    names = [channels[i] for i in order]
    return encode(Frame(performer=performer, seq=seq, t=seq / 120.0, values=[0.0] * len(names), channels=names))


def layouts(vocab_path: Path, channels: list[str], idle_seconds: float, max_layouts: int) -> dict[str, object]:
    """The layout table filled by one sender, and how long after its last frame a newcomer is accepted."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    flags = ["--idle-seconds", str(idle_seconds), "--max-layouts", str(max_layouts)]
    service = Service(vocab_path, endpoint, *flags)
    rng = np.random.default_rng(3)
    out: dict[str, object] = {"max_layouts": max_layouts, "idle_seconds": idle_seconds}
    try:
        with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
            status(session)
            for seq in range(max_layouts - 1):  # the attack as first seen: one id, a new order each frame
                session.put(keys.frames(performer="shuffler"), _shuffled(channels, rng, "shuffler", seq))
            time.sleep(1.0)
            one, _ = status(session)
            out["one_id_refused_layout"] = one.rejected.get("layout", 0)
            for i in range(4 * max_layouts):  # then many ids, until the table is full
                name = f"shuffler-{i}"
                session.put(keys.frames(performer=name), _shuffled(channels, rng, name, 0))
            stopped = time.monotonic()  # the sender's last frame
            time.sleep(0.5)
            full, _ = status(session)
            out["many_ids_refused_layout"] = full.rejected.get("layout", 0) - one.rejected.get("layout", 0)
            seq, accepted_after = 0, None
            while time.monotonic() - stopped < idle_seconds + 30:
                before, _ = status(session)
                session.put(keys.frames(performer="newcomer"), _shuffled(channels, rng, "newcomer", seq))
                seq += 1
                time.sleep(0.25)
                after, _ = status(session)
                if after.frames > before.frames:
                    accepted_after = time.monotonic() - stopped
                    break
            out["newcomer_refused_first"] = seq > 1
            out["newcomer_accepted_after_s"] = None if accepted_after is None else round(accepted_after, 2)
    finally:
        service.stop()
    return out


def types(vocab_path: Path, channels: list[str], per_kind: int) -> dict[str, object]:
    """Every wrong-type fuzz kind sent ``per_kind`` times; each must be counted as ``schema``."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = Service(vocab_path, endpoint)
    try:
        with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
            status(session)
            messages = list(hostile_messages(channels, per_kind * len(TYPE_KINDS), seed=5, kinds=list(TYPE_KINDS)))
            for bad in messages:
                session.put(keys.frames(performer=bad.performer), bad.payload)
            time.sleep(1.5)
            final, _ = status(session)
    finally:
        service.stop()
    return {
        "kinds": list(TYPE_KINDS),
        "sent": len(messages),
        "counted": dict(final.rejected),
        "all_schema": final.rejected == {"schema": len(messages)},
        "accepted": final.frames,
    }


def sigterm(vocab_path: Path, channels: list[str], batches: int) -> dict[str, object]:
    """``batches`` of 1,000 frames, SIGTERM half-way; the final counters against what was sent."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = Service(vocab_path, endpoint)
    lid, row, per_batch, performers = layout_id(channels), [0.0] * len(channels), 1000, 50
    payloads = [
        encode(
            FrameBatch(
                frames=[
                    Frame(performer=f"p{j % performers}", seq=seq, t=seq / 120.0, values=row, layout=lid)
                    for j in range(per_batch)
                    for seq in [b * (per_batch // performers) + j // performers]
                ]
            )
        )
        for b in range(batches)
    ]
    with zenoh.open(zenoh_config("peer", connect=[endpoint])) as session:
        status(session)
        pub = session.declare_publisher(keys.frame_batches(), congestion_control=zenoh.CongestionControl.BLOCK)
        wait_matched(pub)
        began = time.monotonic()
        for i, payload in enumerate(payloads):
            pub.put(payload)
            if i == batches // 2:
                service.process.send_signal(signal.SIGTERM)
        service.process.wait(timeout=120)
        seconds = time.monotonic() - began
    log = service.stop()
    final = json.loads(log.split("stopped: ")[-1].splitlines()[0])
    counted = final["frames"] + sum(final["rejected"].values())
    sent = batches * per_batch
    return {
        "sent": sent,
        "frames": final["frames"],
        "rejected": final["rejected"],
        "counted": counted,
        "uncounted": sent - counted,
        "exit": service.process.returncode,
        "seconds": round(seconds, 2),
    }


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--rounds", type=int, default=10, help="forged puts per login and key (default 10)")
    parser.add_argument("--batches", type=int, default=60, help="batches of 1,000 frames for SIGTERM (default 60)")
    parser.add_argument("--idle-seconds", type=float, default=2.0, help="the service's --idle-seconds (default 2)")
    parser.add_argument("--max-layouts", type=int, default=64, help="the service's --max-layouts (default 64)")
    parser.add_argument("--per-kind", type=int, default=20, help="wrong-type messages per fuzz kind (default 20)")
    args = harness.parse(parser)
    motions, ranges = default_training_set()
    vocab = train(motions, ranges)
    path = vocab.save(Path(tempfile.mkdtemp(prefix="attacks-")) / "attacks.vocab")
    channels = list(vocab.channels)
    report: dict[str, object] = {}
    report["forge"] = f = forge(args.rounds)
    print(f"forge: {f['forged_delivered']} forged messages delivered; own {f['own_delivered']} of {f['own_sent']}")
    report["layouts"] = lay = layouts(path, channels, args.idle_seconds, args.max_layouts)
    print(
        f"layouts: one id refused {lay['one_id_refused_layout']}, many ids refused {lay['many_ids_refused_layout']}; "
        f"newcomer accepted {lay['newcomer_accepted_after_s']} s after the sender stopped "
        f"(idle-seconds {args.idle_seconds})"
    )
    report["types"] = t = types(path, channels, args.per_kind)
    print(f"types: {t['sent']} wrong-type messages, counted {t['counted']}, all schema: {t['all_schema']}")
    report["sigterm"] = s = sigterm(path, channels, args.batches)
    print(f"sigterm: {s['sent']} sent, {s['frames']} taken, rejected {s['rejected']}; uncounted {s['uncounted']}")
    harness.finish(args, report)


if __name__ == "__main__":
    main()
