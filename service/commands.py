"""``primitives serve`` and ``primitives router``.

The node is imported when ``serve`` runs: ``primitives --help`` imports this module, and
``service.node`` takes 2.0 s to import here (its compiled kernels and the vocabulary code).
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import signal
import threading
from typing import Any

from primitives.cli.options import add_model_options, model_from_args
from service.settings import ServiceSettings, ZenohSettings
from service.zconfig import add_zenoh_arguments, insert_setting, load_config_file, open_session, zenoh_config

__all__ = ["router_command", "serve_command"]


class _JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return json.dumps(
            {
                "t": round(record.created, 3),
                "level": record.levelname,
                "logger": record.name,
                "msg": record.getMessage(),
            }
        )


def _wait_for_signal() -> None:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    while not stop.is_set():
        stop.wait(0.5)


def serve_command(parser: argparse.ArgumentParser) -> Any:
    """Recognize actions and behaviors in live frames over Zenoh and publish them with imitation commands.

    Settings come from these flags and from PRIMITIVES_* environment variables (flags win).
    """
    parser.add_argument("--status-every", type=float, default=0.0, help="log the status every N seconds")
    add_model_options(parser, ServiceSettings, "service", skip=set(ZenohSettings.model_fields))
    add_zenoh_arguments(parser)

    def run(args: argparse.Namespace) -> int:
        from threadpoolctl import threadpool_limits

        from primitives.errors import PrimitivesError
        from primitives.vocab.vocabulary import Vocabulary
        from service.node import ServiceNode

        # One BLAS thread: with another process busy, two made single queries ~300x slower.
        threadpool_limits(1)
        settings = model_from_args(args, ServiceSettings, "service")
        if settings.log_json:
            for handler in logging.getLogger().handlers:
                handler.setFormatter(_JsonFormatter())
        logging.getLogger("primitives").setLevel(logging.INFO)
        if settings.vocab is None:
            raise PrimitivesError("no vocabulary: give --vocab FILE or set PRIMITIVES_VOCAB")
        vocab = Vocabulary.load(settings.vocab)
        node = ServiceNode(vocab, settings, str(settings.vocab)).start()
        # What start-up built lives as long as the process: out of the collector's sight, a full
        # collection no longer walks the vocabulary and the libraries (one took 63 ms mid-stream).
        gc.collect()
        gc.freeze()
        log = logging.getLogger("primitives.service")
        log.info("ready: %d units, %d behaviors", vocab.n_units, sum(b.coherent for b in vocab.behaviors))
        try:
            if args.status_every > 0:
                stop = threading.Event()
                for sig in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(sig, lambda *_: stop.set())
                while not stop.wait(args.status_every):
                    log.info("status %s", node.status().model_dump_json())
            else:
                _wait_for_signal()
        finally:
            node.stop()
            log.info("stopped: %s", node.status().model_dump_json())
        return 0

    return run


def router_command(parser: argparse.ArgumentParser) -> Any:
    """Run a Zenoh router (a Python session in router mode) for services, robots and clients to connect through."""
    parser.add_argument(
        "--listen",
        "-l",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="endpoint to listen on (default tcp/0.0.0.0:7447)",
    )
    parser.add_argument("--connect", "-e", action="append", default=None, metavar="ENDPOINT", help="other routers")
    parser.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE",
        help="Zenoh configuration file (JSON5: TLS, access control, authentication); --listen and --connect "
        "apply over it (default: $ZENOH_CONFIG when set)",
    )

    def run(args: argparse.Namespace) -> int:
        import os

        path = args.zenoh_config or os.environ.get("ZENOH_CONFIG") or None
        if path is None:
            listen = args.listen or ["tcp/0.0.0.0:7447"]
            config = zenoh_config("router", args.connect or (), listen)
        else:
            config = load_config_file(path)
            insert_setting(config, "mode", "router")
            if args.listen:
                insert_setting(config, "listen/endpoints", args.listen)
            if args.connect:
                insert_setting(config, "connect/endpoints", args.connect)
            listen = args.listen or [f"the endpoints of {path}"]
        with open_session(config):
            print(f"router listening on {', '.join(listen)}", flush=True)
            _wait_for_signal()
        return 0

    return run
