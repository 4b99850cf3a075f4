"""One way to build the Zenoh configuration: what it sets, and what it refuses."""

from __future__ import annotations

import argparse
import json
import re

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


def test_a_configuration_file_is_the_base_and_given_flags_apply_over_it(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from service.settings import ServiceSettings, ZenohSettings
    from service.zconfig import config_of

    path = tmp_path / "z.json5"
    path.write_text('{ mode: "client", connect: { endpoints: ["tcp/10.0.0.1:7447"] }, /* JSON5 */ }')
    kept = config_of(ZenohSettings(zenoh_config=path))
    assert _get(kept, "mode") == "client" and _get(kept, "connect/endpoints") == ["tcp/10.0.0.1:7447"]
    over = config_of(ZenohSettings(zenoh_config=path, connect=["tcp/127.0.0.1:1"], multicast=False))
    assert _get(over, "connect/endpoints") == ["tcp/127.0.0.1:1"] and _get(over, "mode") == "client"
    assert _get(over, "scouting/multicast/enabled") is False
    # The service's settings mark only what was given; $ZENOH_CONFIG when no file is named.
    monkeypatch.setenv("PRIMITIVES_ZENOH_CONFIG", str(path))
    assert _get(config_of(ServiceSettings().zenoh()), "mode") == "client"
    monkeypatch.delenv("PRIMITIVES_ZENOH_CONFIG")
    monkeypatch.setenv("ZENOH_CONFIG", str(path))
    assert _get(config_of(ZenohSettings()), "connect/endpoints") == ["tcp/10.0.0.1:7447"]


def test_bad_endpoints_and_configuration_files_are_one_line_exit_2(tmp_path, synthetic_vocab, capsys) -> None:  # type: ignore[no-untyped-def]
    from primitives.cli import main

    vocab = synthetic_vocab.save(tmp_path / "v.vocab")
    not_json = tmp_path / "not.json5"
    not_json.write_bytes(b"\x89PNG\r\n\x1a\n")
    unknown_key = tmp_path / "unknown.json5"
    unknown_key.write_text('{ "a": 1 }')
    cases = {
        ("--listen", "nonsense"): r"invalid Zenoh setting listen/endpoints .*Endpoints must be of the form",
        ("--listen", "tls/127.0.0.1:1"): r"cannot open a Zenoh session: .*TLS",
        ("--zenoh-config", str(tmp_path / "missing.json5")): r"missing\.json5: no such file",
        ("--zenoh-config", str(not_json)): r"not\.json5: ",
        ("--zenoh-config", str(unknown_key)): r"unknown\.json5: unknown field",
    }
    for flags, message in cases.items():
        assert main(["serve", "--vocab", str(vocab), *flags]) == 2, flags
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if "error:" in line]
        assert len(lines) == 1 and re.search(message, lines[0]), err
        assert "Traceback" not in err and ".rs:" not in err
    assert main(["router", "--zenoh-config", str(unknown_key)]) == 2
    assert "unknown field" in capsys.readouterr().err
