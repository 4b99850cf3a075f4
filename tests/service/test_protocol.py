"""Wire protocol, settings, ordering, filtering and behavior matching, without the network."""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from primitives.synthesis.behavior import BehaviorPrimitive
from service import keys
from service.codec import _KINDS, MAX_PAYLOAD, CodecError, encode, parse, split_batch
from service.filtering import JointKalman
from service.matching import BehaviorMatcher
from service.ordering import Reorderer
from service.schemas import (
    SCHEMA_VERSION,
    ActionEvent,
    BehaviorEvent,
    ErrorReport,
    Frame,
    FrameBatch,
    ImitationCommand,
    RobotState,
    Status,
)
from service.settings import ServiceSettings


def test_round_trip_and_rejections() -> None:
    frame = Frame(performer="p-1", seq=3, t=0.025, values=[1.0, 2.5], channels=["a rx", "a ry"])
    assert parse(encode(frame)) == frame
    with pytest.raises(CodecError, match=r"^malformed"):
        parse(b"\xc1\xc1\xc1")
    with pytest.raises(CodecError, match=r"^too_large"):
        parse(b"\x00" * (MAX_PAYLOAD + 1))
    with pytest.raises(CodecError, match=r"^schema: unknown message kind"):
        parse(msgpack.packb({"v": 2, "kind": "nope"}))
    with pytest.raises(CodecError, match=r"^non_finite: values"):
        parse(msgpack.packb({"v": 2, "kind": "frame", "performer": "p", "seq": 0, "t": 0.0, "values": [float("nan")]}))
    with pytest.raises(CodecError, match=r"^non_finite: values\.2"):
        inf = {"v": 2, "kind": "frame", "performer": "p", "seq": 0, "t": 0.0, "values": [0.0, 1.0, -np.inf]}
        parse(msgpack.packb(inf))
    with pytest.raises(CodecError, match=r"^schema: performer"):
        parse(msgpack.packb({"v": 2, "kind": "frame", "performer": "a/b", "seq": 0, "t": 0.0, "values": [1.0]}))
    with pytest.raises(CodecError, match=r"^schema: v"):
        parse(
            msgpack.packb(
                {"v": SCHEMA_VERSION + 1, "kind": "frame", "performer": "p", "seq": 0, "t": 0.0, "values": [1.0]}
            )
        )
    with pytest.raises(CodecError, match="schema"):
        parse(encode(frame), ActionEvent)
    # Strict: v and kind are required, and nothing is converted.
    good = {"v": 2, "kind": "frame", "performer": "p", "seq": 0, "t": 0, "values": [1, 2.5]}
    assert parse(msgpack.packb(good)) == Frame(performer="p", seq=0, t=0.0, values=[1.0, 2.5])
    for field in ("v", "kind"):
        with pytest.raises(CodecError, match=rf"^schema: {field}: field required"):
            parse(msgpack.packb({k: v for k, v in good.items() if k != field}))
    for field, value in (("seq", "1"), ("seq", True), ("t", "0.5"), ("t", False), ("values", ["1.0"])):
        with pytest.raises(CodecError, match=rf"^schema: {field}"):
            parse(msgpack.packb({**good, field: value}))
    rows = np.array([[1.0, 2.0], [3.0, -4.5]])
    command = ImitationCommand.pack(rows, robot="r", performer="p", label="x", t0=0, dt=0.01, channels=["a", "b"])
    decoded = parse(encode(command))
    assert isinstance(decoded, ImitationCommand) and np.array_equal(decoded.array(), rows)
    fields = {"robot": "r", "performer": "p", "label": "x", "t0": 0, "dt": 0.01, "channels": ["a", "b"]}
    with pytest.raises(ValueError, match=r"targets has 12 bytes, expected 16 \(2 rows of 2 float32\)"):
        ImitationCommand(n_targets=2, targets=rows.astype("<f4").tobytes()[:12], **fields)
    with pytest.raises(CodecError, match=r"^non_finite: .*finite numbers"):
        parse(encode(command).replace(np.float32(-4.5).tobytes(), np.float32(np.nan).tobytes()))
    with pytest.raises(ValueError, match=r"must be \(n_targets, n_channels\)"):
        ImitationCommand.pack(rows[0], **fields)


def _one_of_each_kind() -> list[BaseModel]:
    """A valid message of every kind, every optional field given."""
    frame = Frame(performer="p", seq=1, t=0.5, values=[1.0], layout="abc", channels=["a"])
    return [
        frame,
        FrameBatch(frames=[frame]),
        ActionEvent(
            performer="p", phase="start", label="x", unit=1, confidence=0.5, start=0.0, end=1.0, seq=1, start_seq=0,
            params=[0.5],
        ),
        BehaviorEvent(
            performer="p", phase="start", behavior=0, label="x", progress=0.5, actions_done=1, confidence=0.5,
            start=0.0, end=1.0,
        ),
        ImitationCommand.pack(
            np.zeros((1, 1)), robot="r", performer="p", label="x", t0=0.0, dt=0.01, channels=["a"], max_speed=[1.0]
        ),
        RobotState(
            robot="r", t=0.0, positions=[1.0], tracking_error_deg=0.5, command_label="x", imitation_rms_deg=1.0,
            imitation_lag_s=0.1, imitation_within_10deg=0.5, imitation_seconds=1.0,
        ),
        ErrorReport(performer="p", reason="schema", detail="x", count=1),
        Status(
            instance="s", uptime_s=1.0, frames=1, rejected={"a": 1}, performers={"p": {"a": 1}}, vocabulary="v",
            page=0, pages=1, latency_ms={"a": {"p50": 1.0}}, rehearsals=1,
        ),
    ]  # fmt: skip


#: One value of each msgpack type, by the JSON schema type it would satisfy.
_PROBES: dict[str, object] = {
    "integer": 7, "number": 7.5, "string": "x", "boolean": True, "null": None, "array": [1], "object": {"a": 1},
    "bytes": b"x",
}  # fmt: skip


def _schema_types(prop: dict[str, Any]) -> set[str]:
    """The probe types a JSON schema property admits (a constant admits none of them)."""
    if "const" in prop or "enum" in prop:
        return set()
    if "anyOf" in prop:
        return set().union(*(_schema_types(p) for p in prop["anyOf"]))
    if "$ref" in prop:
        return {"object"}
    if prop.get("type") == "string" and prop.get("format") == "binary":
        return {"bytes"}
    kind = prop["type"]
    return {kind, "integer"} if kind == "number" else {kind}


def test_every_field_of_every_message_refuses_every_wrong_type() -> None:
    """Nothing is converted: each field of each kind, sent with a value of each type it does not
    admit, is refused as a schema error; the version too (2.0 and True are not 2)."""
    messages = _one_of_each_kind()
    assert {type(m) for m in messages} == set(_KINDS.values())
    tried = 0
    for message in messages:
        model = type(message)
        sent = msgpack.unpackb(encode(message), raw=False)
        assert parse(msgpack.packb(sent)) == message
        properties = model.model_json_schema(mode="validation")["properties"]
        assert set(properties) == set(sent)
        for name, prop in properties.items():
            admitted = _schema_types(prop)
            wrong = [value for kind, value in _PROBES.items() if kind not in admitted]
            if name == "v":
                wrong += [float(SCHEMA_VERSION), str(SCHEMA_VERSION)]
            for value in wrong:
                tried += 1
                with pytest.raises(CodecError, match=rf"^(schema|non_finite): {name}"):
                    parse(msgpack.packb({**sent, name: value}), model)
    assert tried > 300
    batch = {"v": 2.0, "kind": "frames", "frames": [{"performer": "p"}]}
    with pytest.raises(CodecError, match="expected a frame batch"):
        split_batch(msgpack.packb(batch))


def test_keys() -> None:
    assert keys.frames("px", "alice") == "px/performers/alice/frames"
    assert keys.performer_of("px/performers/alice/frames", "px") == "alice"
    assert keys.performer_of("other/performers/alice/frames", "px") is None


def test_settings_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PRIMITIVES_CONNECT", '["tcp/10.0.0.1:7447"]')
    monkeypatch.setenv("PRIMITIVES_SHARD", "1/3")
    monkeypatch.setenv("PRIMITIVES_CONTROL_DT", "0.005")
    s = ServiceSettings()
    assert s.connect == ["tcp/10.0.0.1:7447"] and s.shard == "1/3" and s.control_dt == 0.005
    assert ServiceSettings(shard="2/4").shard == "2/4"  # arguments win over the environment
    monkeypatch.setenv("PRIMITIVES_SHARD", "one of three")
    with pytest.raises(ValueError, match="shard"):
        ServiceSettings()


def test_serve_flags_are_made_from_the_settings_and_win_over_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    import argparse

    from primitives.cli.options import model_from_args
    from service.commands import serve_command

    parser = argparse.ArgumentParser()
    serve_command(parser)
    flags = {a.dest for a in parser._actions}
    assert set(ServiceSettings.model_fields) <= flags  # every setting is a flag
    monkeypatch.setenv("PRIMITIVES_ROBOT", "r2")
    monkeypatch.setenv("PRIMITIVES_REORDER", "2")
    args = parser.parse_args(
        ["--no-commands", "-e", "tcp/127.0.0.1:1", "--connect", "tcp/127.0.0.1:2", "--reorder", "8"]
    )
    s = model_from_args(args, ServiceSettings, "service")
    assert s.connect == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"] and s.commands is False
    assert s.reorder == 8 and s.robot == "r2"  # the flag wins; the environment fills in
    assert s.pipeline().reorder == 8 and s.zenoh().connect == s.connect
    with pytest.raises(ValueError, match=r"(?s)invalid service settings.*reorder"):
        model_from_args(parser.parse_args(["--reorder", "1000"]), ServiceSettings, "service")


def test_reorderer_orders_drops_and_reports() -> None:
    r = Reorderer(reorder=2)
    v = np.zeros(1)
    released = []
    for seq in [0, 1, 3, 2, 2, 5, 6, 7, 1, 9]:
        verdict, out = r.push(seq, 0.0, v)
        released += [(x.seq, x.missing) for x in out]
        if seq == 2 and r.duplicates:
            assert verdict == "duplicate"
    assert released == [(0, 0), (1, 0), (2, 0), (3, 0), (5, 1), (6, 0), (7, 0)]
    assert r.duplicates == 2 and r.late == 0 and r.gaps == 1
    assert [(x.seq, x.missing) for x in r.flush()] == [(9, 1)]


def test_kalman_smooths_estimates_velocity_and_bridges() -> None:
    dt = 1 / 120
    t = np.arange(360) * dt
    truth = np.c_[30 * np.sin(2 * np.pi * t), 40 * t]
    noisy = truth + np.random.default_rng(0).normal(scale=0.5, size=truth.shape)
    k = JointKalman(2, dt)
    states = [k.update(z) for z in noisy]
    out, vel = np.array([s[0] for s in states]), np.array([s[1] for s in states])
    velocity = np.c_[60 * np.pi * np.cos(2 * np.pi * t), np.full_like(t, 40.0)]
    assert np.abs(out - truth)[60:].mean() < np.abs(noisy - truth)[60:].mean()
    raw_velocity = np.gradient(noisy, axis=0) / dt
    assert np.sqrt(((vel - velocity)[60:] ** 2).mean()) < np.sqrt(((raw_velocity - velocity)[60:] ** 2).mean())
    bridged = [k.predict()[0] for _ in range(3)]
    expected = truth[-1] + np.outer(np.arange(1, 4) * dt, [60 * np.pi * np.cos(2 * np.pi * t[-1]), 40.0])
    assert np.abs(np.array(bridged) - expected).max() < 2.0


@pytest.mark.parametrize(
    "dropped", [(450,), (10, 11, 25), (1,)], ids=["when-steady", "while-scheduled", "second-frame"]
)
def test_kalman_equals_filterpy_per_channel_before_and_after_the_gain_is_steady(dropped: tuple[int, ...]) -> None:
    from filterpy.kalman import KalmanFilter

    dt, n = 1 / 120, 3
    z = np.cumsum(np.random.default_rng(1).normal(scale=2.0, size=(900, n)), axis=0)
    k = JointKalman(n, dt)
    references = []
    for c in range(n):
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.F, kf.H, kf.R, kf.Q = k._kf.F, k._kf.H, k._kf.R, k._kf.Q
        kf.x, kf.P = np.array([[z[0, c]], [0.0]]), np.diag([k._kf.R[0, 0], 1e4])
        references.append(kf)
    for i in range(900):
        if i in dropped:  # a dropped frame: the gain leaves its steady state (or its schedule) and returns
            got = k.predict()
            for kf in references:
                kf.predict()
        else:
            got = k.update(z[i])
            if i:
                for c, kf in enumerate(references):
                    kf.predict()
                    kf.update(z[i, c])
        expected = np.array([[kf.x[0, 0], kf.x[1, 0]] for kf in references]).T
        np.testing.assert_allclose(np.array(got), expected, rtol=1e-9, atol=1e-9)
        assert np.array_equal(k.x, np.array(got))
    assert k._step is not None  # the steady product was used


def test_kalman_gains_after_a_reset_come_from_one_shared_schedule() -> None:
    dt, n = 1 / 120, 5
    z = np.cumsum(np.random.default_rng(4).normal(scale=2.0, size=(120, n)), axis=0)
    a, b = JointKalman(n, dt), JointKalman(n, dt, measurement_std=0.5, acceleration_std=2000.0)
    assert a._schedule is b._schedule  # computed once per noise model
    schedule = a._schedule
    assert schedule.step is not None and 10 < len(schedule.gains) < 200
    np.testing.assert_array_equal(schedule.gains[-1], schedule.step[:, 2:])
    assert JointKalman(n, dt, acceleration_std=1000.0)._schedule is not schedule
    # A reset mid-schedule starts it again: the same frames give the same states, bit for bit.
    for row in z[:7]:
        a.update(row)
    a.reset()
    assert [np.array(a.update(row)).tolist() for row in z] == [np.array(b.update(row)).tolist() for row in z]
    assert a._step is not None and a._step is schedule.step
    # frames_to_steady measured frames after a reset, and not one fewer, reach the steady step.
    c = JointKalman(n, dt)
    for row in z[: c.frames_to_steady - 1]:
        c.update(row)
    assert c._step is None
    c.update(z[c.frames_to_steady - 1])
    assert c._step is schedule.step


def test_kalman_blocks_of_frames_equal_frame_by_frame_updates() -> None:
    dt, n = 1 / 120, 4
    z = np.cumsum(np.random.default_rng(2).normal(scale=2.0, size=(700, n)), axis=0)
    one, blocks = JointKalman(n, dt), JointKalman(n, dt)
    sizes = np.random.default_rng(3).integers(1, 30, size=200)
    i, b = 0, 0
    while i < len(z):
        if i >= 350 and b == 0:  # a dropped frame: the gain leaves its steady state and returns
            np.testing.assert_allclose(np.array(blocks.predict()), np.array(one.predict()), rtol=1e-9, atol=1e-9)
            b = 1
        block = z[i : i + sizes[i % 200]]
        expected = np.array([np.array(one.update(row)) for row in block])  # (k, 2, n)
        angles, velocities = blocks.update_many(block)
        np.testing.assert_allclose(np.stack([angles, velocities], axis=1), expected, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(blocks.x, one.x, rtol=1e-9, atol=1e-9)
        i += len(block)
    assert blocks._step is not None  # the steady step (compiled) took the later blocks
    with pytest.raises(ValueError, match=r"z has shape \(3,\), expected \(n_frames, 4\)"):
        blocks.update_many(np.zeros(3))
    from service.filtering import steady_frames

    with pytest.raises(ValueError, match=r"need \(2, 3\), \(3, n\), \(k, n\)"):
        steady_frames(blocks._step, np.zeros((3, 4)), np.zeros((2, 5)), np.zeros((2, 5)), np.zeros((2, 5)))
    with pytest.raises(ValueError, match="must have z's shape"):
        steady_frames(blocks._step, np.zeros((3, 4)), np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((3, 4)))


def test_matcher_follows_a_behavior_and_ends_it() -> None:
    transitions = np.array([[0, 3, 0], [0, 0, 3], [3, 0, 0.0]])
    punch = BehaviorPrimitive(0, [4, 5, 6], transitions, runs=3, size=30, coherent=True)
    once = BehaviorPrimitive(1, [7, 8], np.zeros((2, 2)), runs=1, size=2, coherent=False)
    m = BehaviorMatcher([punch, once])
    phases = [(x.phase, round(x.progress, 2)) for unit in (4, 5, 6, 4) for x in m.push(unit)]
    assert phases == [("start", 0.33), ("progress", 0.67), ("progress", 1.0), ("progress", 1.0)]
    assert m.push(7)[0].phase == "end"  # a non-coherent group is never started
    assert m.current is None


def test_a_status_of_many_performers_decodes() -> None:
    from service.schemas import Status

    status = Status(instance="s", uptime_s=1.0, frames=0, rejected={}, vocabulary="v",
                    performers={f"p{i}": {"frames": i} for i in range(500)})  # fmt: skip
    assert parse(encode(status)) == status


@pytest.fixture(scope="module")
def labelled_performance() -> tuple[Any, Any]:
    """A performance and the vocabulary of its labelled actions."""
    from primitives.data.synthetic import perform
    from primitives.training.trainer import TrainerConfig, train

    p = perform(seed=0)
    return p, train([p.motion], p.ranges(), TrainerConfig(segmentation="labels"))


def test_every_imitation_command_fits_one_message(labelled_performance: tuple[Any, Any]) -> None:
    from primitives.recognize.recognizer import OnlineRecognizer
    from service.imitation import command_for

    p, vocab = labelled_performance
    rec = OnlineRecognizer(vocab)
    decision = [rec.push(f) for f in p.motion.values[:200]][-1]
    assert decision.unit >= 0
    primitive = vocab.primitives[decision.unit]
    duration = len(primitive.synthesize(primitive.params_of(decision.embedding)).frames) / vocab.manifest.fps
    for dt in (0.01, 1e-5):  # 1e-5 s would be far more targets than one message holds
        command = command_for(vocab, decision, "adonis", "p", 1.0, dt)
        assert command is not None and len(encode(command)) <= MAX_PAYLOAD
        assert command.n_targets * command.dt == pytest.approx(duration, rel=0.02)
        assert np.isfinite(command.array()).all() and command.array().shape == (command.n_targets, 20)
    assert command.dt > 1e-5  # the long one went out at a coarser step


def test_a_command_starts_where_the_performer_is_and_carries_the_training_speeds(
    labelled_performance: tuple[Any, Any],
) -> None:
    from primitives.recognize.recognizer import OnlineRecognizer
    from service.imitation import command_for

    p, vocab = labelled_performance
    rec = OnlineRecognizer(vocab)
    decisions = [rec.push(f) for f in p.motion.values[:200]]
    end = max(i for i, d in enumerate(decisions) if d.unit >= 0)
    recent = p.motion.values[end - vocab.manifest.window_frames + 1 : end + 1]
    aligned = command_for(vocab, decisions[end], "adonis", "p", 1.0, 0.01, recent)
    whole = command_for(vocab, decisions[end], "adonis", "p", 1.0, 0.01)
    anchored = command_for(vocab, decisions[end], "adonis", "p", 1.0, 0.01, recent, anchor=0.5)
    assert aligned is not None and whole is not None and anchored is not None
    now = p.motion.values[end]
    # The aligned command's first target is nearer the performer's posture now than the action's start.
    assert np.abs(aligned.array()[0] - now).mean() < np.abs(whole.array()[0] - now).mean()
    assert aligned.n_targets < whole.n_targets
    # Anchored, it starts at that posture (float32 on the wire) and fades to the primitive within 0.5 s.
    np.testing.assert_allclose(anchored.array()[0], now, atol=1e-3)
    later = round(0.6 / anchored.dt)
    if later < anchored.n_targets:
        np.testing.assert_allclose(anchored.array()[later], aligned.array()[later], atol=1e-3)
    assert aligned.max_speed == vocab.manifest.max_speed_degrees and len(aligned.max_speed or []) == 20
    with pytest.raises(ValueError, match="max_speed has 1 entries"):
        ImitationCommand.pack(np.zeros((2, 2)), robot="r", performer="p", label="x", t0=0, dt=0.01,
                              channels=["a", "b"], max_speed=[1.0])  # fmt: skip


# -- property-based: nothing a payload holds makes parsing fail in any other way than a CodecError --
_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=20)
    | st.binary(max_size=20)
)
_values = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=5),
    max_leaves=20,
)
_frame_like = st.fixed_dictionaries(
    {},
    optional={
        "v": st.sampled_from([2, 1, 3, "2", True]) | _scalars,
        "kind": st.sampled_from(list(_KINDS)) | _scalars,
        "performer": st.sampled_from(["p", "a/b", "x" * 65, ""]) | _scalars,
        "seq": st.integers(-5, 2**64 - 1) | _scalars,
        "t": st.floats() | _scalars,
        "values": st.lists(st.floats(), max_size=600) | _values,
        "layout": st.text(max_size=80) | _scalars,
        "channels": st.lists(st.text(max_size=70), max_size=5) | _values,
        "extra": _values,
    },
)


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=2048))
def test_any_bytes_parse_or_raise_a_codec_error(payload: bytes) -> None:
    try:
        parse(payload)
    except CodecError as error:
        assert error.reason in ("malformed", "schema", "non_finite", "too_large")


@settings(max_examples=400, deadline=None)
@given(_frame_like)
def test_any_message_like_map_validates_or_raises_a_codec_error(obj: dict[str, Any]) -> None:
    payload = msgpack.packb(obj, use_bin_type=True)
    for expect in (None, Frame):
        try:
            message = parse(payload, expect)
        except CodecError as error:
            assert error.reason in ("malformed", "schema", "non_finite", "too_large")
        else:  # what validates survives a round trip unchanged
            assert parse(encode(message), type(message)) == message


@settings(max_examples=300, deadline=None)
@given(
    st.binary(max_size=1024)
    | st.lists(_frame_like | _values, max_size=6).map(lambda fs: {"v": 2, "kind": "frames", "frames": fs})
    | _frame_like
)
def test_any_batch_splits_into_frames_or_raises_a_codec_error(obj: Any) -> None:
    """Bytes or batch-like maps: a CodecError, or frames each of which parses or raises one."""
    from service.codec import split_batch, validate

    payload = obj if isinstance(obj, bytes) else msgpack.packb(obj, use_bin_type=True)
    try:
        frames = split_batch(payload)
    except CodecError as error:
        assert error.reason in ("malformed", "schema", "too_large")
        return
    assert 1 <= len(frames) <= 1024
    for performer, raw in frames:
        assert performer is None or isinstance(performer, str)
        if performer is None:
            continue
        try:
            frame = validate(raw, Frame)
        except CodecError as error:
            assert error.reason in ("malformed", "schema", "non_finite", "too_large")
        else:
            assert isinstance(frame, Frame) and frame.performer == performer
