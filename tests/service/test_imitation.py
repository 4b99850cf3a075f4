"""Imitation commands: unknown motion mirrored, held, and the mirror command itself."""

from __future__ import annotations

import numpy as np
import pytest

from models.adonis import JOINTS
from models.robot import CommandFollower
from models.sim import AdonisSim
from primitives.data.motion import Motion
from primitives.data.synthetic import PROGRAM, perform
from primitives.training.trainer import TrainerConfig, train
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary
from service.codec import MAX_PAYLOAD, encode
from service.imitation import mirror_command
from service.pipeline import PerformerPipeline
from service.schemas import ImitationCommand
from service.settings import PipelineSettings


@pytest.fixture(scope="module")
def without_waves() -> Vocabulary:
    """A vocabulary that has never seen a wave."""
    program = tuple((b, r) for b, r in PROGRAM if not b.startswith("wave"))
    p, q = perform(program=program, seed=0), perform(program=program, seed=1)
    return train([p.motion, q.motion], p.ranges(0) + q.ranges(1), TrainerConfig(segmentation="labels"))


def _closed_loop(
    vocab: Vocabulary, motion: Motion, settings: PipelineSettings
) -> tuple[np.ndarray, list[ImitationCommand]]:
    """Adonis driven by the pipeline's commands in lock step with ``motion``: the executed joints per frame."""
    pipeline = PerformerPipeline(vocab, "p", settings)
    sim = AdonisSim()
    follower = CommandFollower(sim)
    executed = np.zeros((motion.n_frames, len(JOINTS)))
    commands: list[ImitationCommand] = []
    for i, row in enumerate(motion.values):
        t = i / motion.fps
        while sim.time < t - 1e-9:
            follower.step()
        executed[i] = sim.positions
        pipeline.push(i, t, row)
        command = pipeline.take_command()
        if command is not None:
            commands.append(command)
            follower.accept(command.channels, command.array(), command.dt, command.label, command.max_speed)
    sim.close()
    return executed, commands


def test_a_mirror_command_carries_the_posture_on_at_its_velocity(synthetic_vocab: Vocabulary) -> None:
    n = len(synthetic_vocab.channels)
    posture, velocity = np.linspace(-30.0, 30.0, n), np.linspace(20.0, -20.0, n)
    command = mirror_command(synthetic_vocab, posture, velocity, "adonis", "p", 2.0, 0.01, 0.1)
    rows = command.array()
    assert command.label == UNKNOWN and command.t0 == 2.0 and rows.shape == (11, n)
    assert command.dt == pytest.approx(0.01) and len(encode(command)) <= MAX_PAYLOAD
    np.testing.assert_allclose(rows[0], posture, atol=1e-4)
    np.testing.assert_allclose(rows[-1], posture + 0.1 * velocity, atol=1e-4)
    assert command.max_speed == synthetic_vocab.manifest.max_speed_degrees
    with pytest.raises(ValueError, match="posture and velocity must have shape"):
        mirror_command(synthetic_vocab, posture[:-1], velocity, "adonis", "p", 2.0, 0.01, 0.1)
    with pytest.raises(ValueError, match="horizon and dt must be > 0"):
        mirror_command(synthetic_vocab, posture, velocity, "adonis", "p", 2.0, 0.01, 0.0)


def test_unknown_motion_is_mirrored_by_default_and_held_on_request(without_waves: Vocabulary) -> None:
    waves = perform(program=(("wave_both", 4),), seed=3).motion
    assert PipelineSettings().unknown_motion == "mirror"
    mirrored, commands = _closed_loop(without_waves, waves, PipelineSettings())
    held, held_commands = _closed_loop(without_waves, waves, PipelineSettings(unknown_motion="hold"))
    unknown = [c for c in commands if c.label == UNKNOWN]
    assert len(unknown) >= 0.5 * waves.duration / 0.1  # renewed every 0.1 s while the motion is unknown
    assert not [c for c in held_commands if c.label == UNKNOWN]
    # After the first window, the mirroring robot stays with the waving performer; the holding one does not.
    start = without_waves.manifest.window_frames + round(0.5 * waves.fps)
    error_mirrored = np.sqrt(np.mean((mirrored[start:] - waves.values[start:]) ** 2))
    error_held = np.sqrt(np.mean((held[start:] - waves.values[start:]) ** 2))
    assert error_mirrored < 5.0 and error_mirrored < 0.5 * error_held, (error_mirrored, error_held)
