"""``primitives watch``: print recognized actions and behaviors as they happen."""

from __future__ import annotations

import argparse
import json
import signal
import threading
import time
from typing import Any

import zenoh

from service import keys
from service.codec import CodecError, parse
from service.zconfig import add_zenoh_arguments, config_from_args, open_session, zenoh_settings

__all__ = ["event_record", "watch_command"]


def event_record(message: Any) -> dict[str, Any] | None:
    """The ``--json`` record of an action (start, end, revision) or behavior event."""
    kind = getattr(message, "kind", None)
    if kind == "action" and message.phase == "start":
        return {"kind": "action", "performer": message.performer, "label": message.label,
                "confidence": round(message.confidence, 3), "start": message.start, "end": message.end,
                "unit": message.unit, "params": message.params, "seq": message.seq,
                "start_seq": message.start_seq}  # fmt: skip
    if kind == "action" and message.phase == "end":
        return {"kind": "action_end", "performer": message.performer, "label": message.label,
                "confidence": round(message.confidence, 3), "start": message.start, "end": message.end}  # fmt: skip
    if kind == "action" and message.phase == "revise":
        return {"kind": "action_revised", "performer": message.performer, "label": message.label,
                "confidence": round(message.confidence, 3), "start": message.start, "unit": message.unit,
                "seq": message.seq, "start_seq": message.start_seq}  # fmt: skip
    if kind == "behavior":
        return {"kind": "behavior", "performer": message.performer, "label": message.label, "phase": message.phase,
                "confidence": round(message.confidence, 3), "progress": round(message.progress, 3),
                "start": message.start, "end": message.end}  # fmt: skip
    return None


def watch_command(parser: argparse.ArgumentParser) -> Any:
    """Subscribe to recognized actions and behaviors and print them (human readable, or --json lines)."""
    parser.add_argument("--performer", "-p", default="*", help="performer id or * (default)")
    parser.add_argument("--json", action="store_true", help="one JSON object per event")
    parser.add_argument("--ends", action="store_true", help="also print action ends")
    parser.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: until interrupted)")
    add_zenoh_arguments(parser)

    def run(args: argparse.Namespace) -> int:
        prefix = zenoh_settings(args).prefix
        lock = threading.Lock()

        def show(sample: zenoh.Sample) -> None:
            try:
                record = event_record(parse(sample.payload.to_bytes()))
            except CodecError:
                return
            if record is None or (record["kind"] == "action_end" and not args.ends):
                return
            with lock:
                if args.json:
                    print(json.dumps(record), flush=True)
                elif record["kind"].startswith("action"):
                    mark = {"action_end": "end  ", "action_revised": "revis"}.get(record["kind"], "start")
                    print(f"{record['start']:9.2f}s {record['performer']:<14} action   {mark} {record['label']:<28} "
                          f"conf {record['confidence']:.2f}", flush=True)  # fmt: skip
                else:
                    print(f"{record['start']:9.2f}s {record['performer']:<14} behavior {record['phase']:<8} "
                          f"{record['progress']:4.0%} {record['label']}", flush=True)  # fmt: skip

        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        with open_session(config_from_args(args)) as s:
            subs = [s.declare_subscriber(keys.actions(prefix, args.performer), show),
                    s.declare_subscriber(keys.behaviors(prefix, args.performer), show)]  # fmt: skip
            deadline = time.monotonic() + args.seconds if args.seconds > 0 else None
            while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
                stop.wait(0.1)
            for sub in subs:
                sub.undeclare()
        return 0

    return run
