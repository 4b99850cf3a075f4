"""Imitation figures against the performer, and the command follower's speed, acceleration and range limits."""

from __future__ import annotations

import numpy as np
import pytest

from models.adonis import JOINTS
from models.fidelity import imitation_fidelity, imitation_report, joint_speeds
from models.mapping import ChannelMap
from models.robot import CommandFollower
from models.sim import AdonisSim
from primitives.data.synthetic import ADONIS_CHANNELS, perform

CHANNELS = [j.channel for j in JOINTS]


def _performer() -> tuple[np.ndarray, np.ndarray]:
    motion = perform(seed=4).motion
    return ChannelMap(list(motion.channels))(motion.values[:600]), np.arange(600) / motion.fps


def test_a_delayed_copy_has_its_delay_as_lag_and_no_error() -> None:
    reference, times = _performer()
    fit = imitation_fidelity(reference, times, reference, times + 0.25, CHANNELS)
    assert fit.lag_s == pytest.approx(0.25, abs=1e-6)
    assert fit.rms_deg < 1e-9 and fit.within_share == 1.0
    assert fit.frames > 0.5 * len(times) and len(fit.per_joint_rms_deg) == 20


def test_an_offset_joint_shows_in_its_figure_and_in_the_within_share() -> None:
    reference, times = _performer()
    executed = reference.copy()
    elbow = CHANNELS.index("relbow rx")
    executed[:, elbow] += 12.0  # one joint 12 degrees off, all the time
    fit = imitation_fidelity(reference, times, executed, times, CHANNELS, max_lag=0.0)
    assert fit.per_joint_rms_deg[elbow] == pytest.approx(12.0)
    assert fit.rms_deg == pytest.approx(12.0 / np.sqrt(20))
    assert fit.within_share == 0.0  # every frame has one joint beyond 10 degrees
    assert imitation_fidelity(reference, times, executed, times, max_lag=0.0, within_deg=13.0).within_share == 1.0


def test_the_error_splits_by_whether_recognition_named_the_right_action() -> None:
    reference, times = _performer()
    executed = reference.copy()
    executed[300:] += 5.0  # the second half goes wrong
    truth = np.array(["a"] * 600, dtype=object)
    recognized = np.array(["a"] * 300 + ["b"] * 300, dtype=object)
    report = imitation_report(reference, times, executed, times, recognized, truth, CHANNELS, max_lag=0.0)
    assert report.rms_right_deg == pytest.approx(0.0) and report.rms_wrong_deg == pytest.approx(5.0)
    assert report.wrong_share == pytest.approx(1.0)
    figures = report.figures()
    assert figures["imitation_per_action"] == {"a": 0.0, "b": 5.0}
    assert {"imitation_rms_deg", "imitation_lag_s", "imitation_within_10deg"} <= set(figures)


def test_inputs_are_checked_with_their_names() -> None:
    reference, times = _performer()
    with pytest.raises(ValueError, match="executed has 3 joints"):
        imitation_fidelity(reference, times, reference[:, :3], times)
    with pytest.raises(ValueError, match="times must increase"):
        imitation_fidelity(reference, times[::-1].copy(), reference, times)
    with pytest.raises(ValueError, match="less than half"):
        imitation_fidelity(reference, times, reference[:10], times[:10])
    with pytest.raises(ValueError, match="values must be"):
        joint_speeds(reference[:2], 0.01)


def test_a_raised_arm_stays_raised_in_the_mapping() -> None:
    # 190 degrees of abduction is past Adonis' 180: it clamps to 180, not to the range's other end.
    row = np.zeros(20)
    row[ADONIS_CHANNELS.index("lshoulder rz")] = 190.0
    row[ADONIS_CHANNELS.index("lelbow rx")] = 360.0 + 40.0  # a whole turn more than 40
    mapped = ChannelMap(ADONIS_CHANNELS)(row)[0]
    assert mapped[ADONIS_CHANNELS.index("lshoulder rz")] == 180.0
    assert mapped[ADONIS_CHANNELS.index("lelbow rx")] == pytest.approx(40.0)


def _follow(targets: np.ndarray, dt: float, max_speed: list[float] | None, seconds: float) -> tuple[float, float]:
    """Peak executed speed over the limit, and the lowest elbow angle, following one command."""
    sim = AdonisSim()
    follower = CommandFollower(sim)
    follower.accept(list(ADONIS_CHANNELS), targets, dt, "test", max_speed)
    lowest = np.inf
    elbow = ADONIS_CHANNELS.index("lelbow rx")
    while sim.time < seconds:
        follower.step()
        lowest = min(lowest, sim.positions[elbow])
    sim.close()
    return float(follower.peak_speed_ratio.max()), float(lowest)


def test_a_jump_in_the_command_is_taken_at_the_speed_limit_and_stops_at_the_joint_range() -> None:
    # Elbow from 140 degrees down to its -5 limit within one 10 ms step, far faster than allowed.
    targets = np.zeros((60, 20))
    elbow = ADONIS_CHANNELS.index("lelbow rx")
    targets[:2, elbow] = 140.0
    targets[2:, elbow] = -5.0
    limit = [300.0] * 20
    ratio, lowest = _follow(targets, 0.01, limit, 1.0)
    assert ratio <= 1.1  # executed speed within 10% of the command's limit
    assert lowest >= -5.5  # no run into the limit at speed
    # Without a command limit, the joint's own (720 degrees/s for the elbow) holds.
    ratio, _ = _follow(targets, 0.01, None, 1.0)
    assert ratio <= 1.1


def test_the_synthetic_performance_is_executed_within_the_training_speeds() -> None:
    motion = perform(seed=5).motion
    values = motion.values[:400]
    speeds, _ = joint_speeds(values, 1.0 / motion.fps)
    ratio, _ = _follow(values, 1.0 / motion.fps, speeds.tolist(), 400 / motion.fps)
    assert ratio <= 1.1


def test_without_new_commands_the_robot_holds_where_it_is() -> None:
    # A slow 4 s sweep of the elbow; the sender goes silent after its first command.
    elbow = ADONIS_CHANNELS.index("lelbow rx")
    targets = np.zeros((400, 20))
    targets[:, elbow] = np.linspace(0.0, 120.0, 400)
    positions = {}
    for hold_after in (None, 0.5):
        sim = AdonisSim()
        follower = CommandFollower(sim, hold_after=hold_after)
        follower.accept(list(ADONIS_CHANNELS), targets, 0.01, "sweep")
        trace = []
        while sim.time < 3.0:
            follower.step()
            trace.append(sim.positions[elbow])
        sim.close()
        positions[hold_after] = np.array(trace)
        if hold_after is not None:
            assert follower.abandoned == 1
    followed, held = positions[None], positions[0.5]
    assert followed[-1] > 80.0  # followed to 3 s of its 4
    assert 15.0 < held[-1] < 30.0  # stopped near where it was at 0.5 s (15 degrees), braking
    assert np.ptp(held[-1000:]) < 0.5  # and holds still
    sim = AdonisSim()
    with pytest.raises(ValueError, match="hold_after must be > 0"):
        CommandFollower(sim, hold_after=0.0)
    sim.close()


def _leave_the_range_end(follower_class: type[CommandFollower]) -> tuple[float, int]:
    """Both shoulders resting at the end of their flexion range, then swung up and out."""
    t = np.arange(0.0, 2.0, 0.01)
    targets = np.zeros((len(t), 20))
    rise = np.clip((t - 0.5) / 0.5, 0.0, 1.0)
    for side in "lr":
        targets[:, ADONIS_CHANNELS.index(f"{side}shoulder rx")] = -60.0 + 100.0 * rise**2
        targets[:, ADONIS_CHANNELS.index(f"{side}shoulder rz")] = 90.0 * np.sin(np.pi * rise)
    sim = AdonisSim()
    follower = follower_class(sim)
    follower.accept(list(ADONIS_CHANNELS), targets, 0.01, "test")
    engaged = 0
    while sim.time < 2.0:
        follower.step()
        engaged += int(sim.data.nefc > 0)
    sim.close()
    return float(follower.peak_acceleration_ratio.max()), engaged


def test_a_joint_at_the_end_of_its_range_never_engages_the_limit_and_accelerations_hold() -> None:
    # A servo resting at a range's end sags past it; in the CMU streams (bench/imitation.py) the
    # release of that joint-limit constraint kicked the coupled shoulder to 2.2x its limit.
    peak, engaged = _leave_the_range_end(CommandFollower)
    assert engaged == 0  # physics steps with a joint-limit constraint active
    assert peak <= 1.0, peak

    class AtTheEnds(CommandFollower):
        LIMIT_MARGIN = 0.0
        ACCELERATION_SHARE = 1.0

    peak_at_ends, engaged_at_ends = _leave_the_range_end(AtTheEnds)
    assert engaged_at_ends > 0 and peak_at_ends > 1.0  # the test can tell the difference
