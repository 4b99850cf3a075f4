"""One way to build a Zenoh configuration, shared by the service, the robot and the clients."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import zenoh

from primitives.cli.options import add_model_options, model_from_args
from service.settings import ZenohSettings

__all__ = ["add_zenoh_arguments", "config_from_args", "config_of", "zenoh_config", "zenoh_settings"]


def zenoh_config(
    mode: str = "peer",
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    multicast: bool = False,
    shared_memory: bool = False,
) -> zenoh.Config:
    """A :class:`zenoh.Config` from plain settings.

    Multicast scouting is off unless asked for: tests and the compose setup connect explicitly.
    A peer with neither ``connect`` nor ``listen`` listens on ``tcp/127.0.0.1:0`` only.

    Zenoh's shared-memory transport is off unless asked for. It moves every message over 3 KB
    between processes on one host (here: imitation commands) through shared memory, and sets
    itself up on the first such message: that publication took 5-7 ms, against 0.1-0.3 ms
    for the others, in ``bench/service_bench.py``.
    """
    if mode not in ("peer", "client", "router"):
        raise ValueError(f"mode must be peer, client or router, got {mode!r}")
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", json.dumps(bool(multicast)))
    config.insert_json5("transport/shared_memory/enabled", json.dumps(bool(shared_memory)))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    elif mode != "client":
        config.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    return config


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The :class:`~service.settings.ZenohSettings` options of every command (``-e``/``-l`` for short)."""
    add_model_options(parser, ZenohSettings, "zenoh", aliases={"connect": ["-e"], "listen": ["-l"]})


def zenoh_settings(args: argparse.Namespace) -> ZenohSettings:
    """The :class:`~service.settings.ZenohSettings` of the flags of :func:`add_zenoh_arguments`."""
    return model_from_args(args, ZenohSettings, "zenoh")


def config_of(settings: ZenohSettings) -> zenoh.Config:
    """The configuration for some :class:`~service.settings.ZenohSettings`."""
    return zenoh_config(settings.mode, settings.connect, settings.listen, settings.multicast, settings.shared_memory)


def config_from_args(args: argparse.Namespace) -> zenoh.Config:
    """The configuration for the flags of :func:`add_zenoh_arguments` (a peer unless ``--mode``)."""
    return config_of(zenoh_settings(args))
