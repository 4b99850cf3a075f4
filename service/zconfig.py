"""One way to build a Zenoh configuration, shared by the service, the robot and the clients."""

from __future__ import annotations

import argparse
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import zenoh

from primitives.cli.options import add_model_options, model_from_args
from primitives.errors import PrimitivesError
from service.settings import ZenohSettings

__all__ = [
    "add_zenoh_arguments",
    "config_from_args",
    "config_of",
    "insert_setting",
    "load_config_file",
    "open_session",
    "zenoh_config",
    "zenoh_message",
    "zenoh_settings",
]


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
    insert_setting(config, "mode", mode)
    insert_setting(config, "scouting/multicast/enabled", bool(multicast))
    insert_setting(config, "transport/shared_memory/enabled", bool(shared_memory))
    if connect:
        insert_setting(config, "connect/endpoints", list(connect))
    if listen:
        insert_setting(config, "listen/endpoints", list(listen))
    elif mode != "client":
        insert_setting(config, "listen/endpoints", ["tcp/127.0.0.1:0"])
    return config


def insert_setting(config: zenoh.Config, key: str, value: object) -> None:
    """Set ``key`` (a Zenoh configuration path) to ``value``; a value Zenoh refuses is one clear error."""
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as error:
        raise PrimitivesError(f"invalid Zenoh setting {key} = {value!r}: {zenoh_message(error)}") from None


def load_config_file(path: str | Path) -> zenoh.Config:
    """A Zenoh configuration read from a JSON5 file.

    Raises
    ------
    PrimitivesError
        Naming the file, when it cannot be read or is not a valid Zenoh configuration.
    """
    path = Path(path)
    if not path.is_file():
        raise PrimitivesError(f"Zenoh configuration {path}: no such file")
    try:
        return zenoh.Config.from_file(str(path))
    except zenoh.ZError as error:
        raise PrimitivesError(f"Zenoh configuration {path}: {zenoh_message(error)}") from None


def open_session(config: zenoh.Config) -> zenoh.Session:
    """``zenoh.open``, with a failure (a bad endpoint, a port in use, missing certificates) one clear error.

    Raises
    ------
    PrimitivesError
    """
    try:
        return zenoh.open(config)
    except zenoh.ZError as error:
        raise PrimitivesError(f"cannot open a Zenoh session: {zenoh_message(error)}") from None


def zenoh_message(error: BaseException) -> str:
    """Zenoh's error text without its wrappers and source locations, on one line."""
    text = " ".join(str(error).split())
    quoted = re.search(r'msg: "(.*?)"', text)
    if quoted:
        text = quoted.group(1)
    text = re.sub(r"\s*\bat \S+\.rs:\d+\.?", "", text)
    return text[:300]


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The :class:`~service.settings.ZenohSettings` options of every command (``-e``/``-l`` for short)."""
    add_model_options(parser, ZenohSettings, "zenoh", aliases={"connect": ["-e"], "listen": ["-l"]})


def zenoh_settings(args: argparse.Namespace) -> ZenohSettings:
    """The :class:`~service.settings.ZenohSettings` of the flags of :func:`add_zenoh_arguments`."""
    return model_from_args(args, ZenohSettings, "zenoh")


def config_of(settings: ZenohSettings) -> zenoh.Config:
    """The configuration for some :class:`~service.settings.ZenohSettings`.

    Without a configuration file (``zenoh_config``, else ``$ZENOH_CONFIG``) it is
    :func:`zenoh_config` of the settings. With one, the file is the base and only the settings
    that were given (``model_fields_set``) are applied over it; the file's own values stay.
    """
    path = settings.zenoh_config or os.environ.get("ZENOH_CONFIG") or None
    if path is None:
        return zenoh_config(
            settings.mode, settings.connect, settings.listen, settings.multicast, settings.shared_memory
        )
    config = load_config_file(path)
    given = settings.model_fields_set
    keys = {
        "mode": "mode",
        "connect": "connect/endpoints",
        "listen": "listen/endpoints",
        "multicast": "scouting/multicast/enabled",
        "shared_memory": "transport/shared_memory/enabled",
    }
    for name, key in keys.items():
        if name in given:
            insert_setting(config, key, getattr(settings, name))
    return config


def config_from_args(args: argparse.Namespace) -> zenoh.Config:
    """The configuration for the flags of :func:`add_zenoh_arguments` (a peer unless ``--mode``)."""
    return config_of(zenoh_settings(args))
