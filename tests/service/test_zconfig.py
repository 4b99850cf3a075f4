"""One way to build the Zenoh configuration: what it sets, and what it refuses."""

from __future__ import annotations

import argparse
import json

import pytest

from service.zconfig import add_zenoh_arguments, config_from_args, zenoh_config


def _get(config, key: str):  # type: ignore[no-untyped-def]
    return json.loads(config.get_json(key))


def test_defaults_are_local_and_explicit() -> None:
    config = zenoh_config()
    assert _get(config, "mode") == "peer"
    assert _get(config, "scouting/multicast/enabled") is False
    assert _get(config, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    # Shared memory set itself up on the first large message, which then took 5-7 ms.
    assert _get(config, "transport/shared_memory/enabled") is False


def test_settings_reach_the_configuration() -> None:
    config = zenoh_config("client", connect=["tcp/127.0.0.1:7447"], multicast=True, shared_memory=True)
    assert _get(config, "mode") == "client"
    assert _get(config, "connect/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _get(config, "scouting/multicast/enabled") is True
    assert _get(config, "transport/shared_memory/enabled") is True


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="mode must be peer, client or router"):
        zenoh_config("server")


def test_every_command_takes_the_same_flags() -> None:
    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser)
    args = parser.parse_args(["-e", "tcp/127.0.0.1:1", "--shared-memory", "--multicast"])
    assert args.connect == ["tcp/127.0.0.1:1"] and args.shared_memory and args.multicast
    assert _get(config_from_args(args), "transport/shared_memory/enabled") is True
    assert _get(config_from_args(args), "connect/endpoints") == ["tcp/127.0.0.1:1"]
    defaults = parser.parse_args([])
    assert defaults.shared_memory is None and defaults.connect is None
    assert _get(config_from_args(defaults), "mode") == "peer"
    assert _get(config_from_args(defaults), "transport/shared_memory/enabled") is False
