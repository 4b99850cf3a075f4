"""Imitation commands: the recognized action's primitive, instantiated for the robot.

The parameters come from the observed window's projection into the embedding
(:meth:`~primitives.synthesis.action.ActionPrimitive.params_of`), so the robot performs the instance
of the action nearest to what was seen. With the newest observed frames, the trajectory starts
where the performer is within the action (:func:`~primitives.synthesis.phase.align_phase`), not at
the action's beginning a window ago. The trajectory is resampled to the robot's control rate and
carries the training motion's largest joint speeds, which the robot keeps below.

Motion the vocabulary does not know has no primitive to imitate it by. With
``--unknown-motion mirror`` the robot copies it instead (:func:`mirror_command`): the performer's
filtered posture, carried on at its filtered velocity until the next command.
"""

from __future__ import annotations

import numpy as np

from primitives.recognize.recognizer import Decision
from primitives.segment.resampling import resample
from primitives.synthesis.phase import align_phase
from primitives.vocab.vocabulary import UNKNOWN, Vocabulary
from service.codec import MAX_PAYLOAD
from service.schemas import MAX_TARGETS, ImitationCommand

__all__ = ["command_for", "mirror_command"]

# Bytes of a command besides its targets and channel names (ids, label, times), with room.
_ENVELOPE = 1024


def command_for(
    vocab: Vocabulary,
    decision: Decision,
    robot: str,
    performer: str,
    t0: float,
    dt: float,
    recent: np.ndarray | None = None,
    anchor: float = 0.0,
) -> ImitationCommand | None:
    """The command imitating ``decision``'s action, or None for unknown motion or a unit without primitive.

    Parameters
    ----------
    vocab : Vocabulary
    decision : Decision
    robot, performer : str
    t0 : float
        Time of the newest frame, seconds.
    dt : float
        Seconds between the command's targets.
    recent : ndarray of shape (w, n_channels), optional
        The newest observed frames, oldest first: the command then starts at the performer's
        phase of the action. Without them it starts at the action's beginning.
    anchor : float, default=0.0
        Seconds over which the command's start is moved onto the newest observed posture: the
        difference at the start, fading linearly to none (needs ``recent``; 0: the primitive as
        synthesized).
    """
    primitive = vocab.primitives.get(decision.unit) if decision.unit >= 0 else None
    if primitive is None:
        return None
    shape = primitive.interpolate(primitive.params_of(decision.embedding))
    if recent is not None and len(recent) > 0:
        fps = vocab.manifest.fps
        frames = resample(shape.trajectory, max(2, round(shape.duration * fps)))
        rest = frames[align_phase(frames, recent) :]
        if len(rest) < 2:
            rest = np.vstack([rest, rest[-1:]])
        if anchor > 0:
            offset = recent[-1] - rest[0]
            offset -= 360.0 * np.round(offset / 360.0)  # the posture, not whole turns
            fade = np.clip(1.0 - np.arange(len(rest)) / (anchor * fps), 0.0, 1.0)
            rest = rest + fade[:, None] * offset[None, :]
        trajectory, duration = rest, (len(rest) - 1) / fps
    else:
        trajectory, duration = shape.trajectory, shape.duration
    n = max(2, round(duration / dt) + 1)
    # Every command must fit one message: a long action is sent at a coarser step instead.
    most = min(MAX_TARGETS, (MAX_PAYLOAD - _ENVELOPE - 72 * len(vocab.channels)) // (4 * len(vocab.channels)))
    if n > most:
        n, dt = most, duration / (most - 1)
    speeds = vocab.manifest.max_speed_degrees
    return ImitationCommand.pack(
        resample(trajectory, n),
        robot=robot,
        performer=performer,
        label=decision.label,
        t0=t0,
        dt=max(dt, 1e-6),
        channels=list(vocab.channels),
        clamped=shape.clamped,
        max_speed=list(speeds) if speeds is not None else None,
    )


def mirror_command(
    vocab: Vocabulary,
    posture: np.ndarray,
    velocity: np.ndarray,
    robot: str,
    performer: str,
    t0: float,
    dt: float,
    horizon: float,
) -> ImitationCommand:
    """The command copying the performer's own motion, for motion without a primitive.

    Parameters
    ----------
    vocab : Vocabulary
    posture, velocity : ndarray of shape (n_channels,)
        The performer's filtered joint angles (degrees) and velocities (degrees/s) at ``t0``.
    robot, performer : str
    t0 : float
        Time of the newest frame, seconds.
    dt : float
        Seconds between the command's targets.
    horizon : float
        Seconds the posture is carried on at ``velocity`` (the next command replaces it).
    """
    n_channels = len(vocab.channels)
    posture = np.asarray(posture, dtype=np.float64)
    velocity = np.asarray(velocity, dtype=np.float64)
    if posture.shape != (n_channels,) or velocity.shape != (n_channels,):
        raise ValueError(
            f"posture and velocity must have shape ({n_channels},), got {posture.shape} and {velocity.shape}"
        )
    if not (horizon > 0 and dt > 0):
        raise ValueError(f"horizon and dt must be > 0 seconds, got {horizon} and {dt}")
    n = max(2, round(horizon / dt) + 1)
    ahead = np.linspace(0.0, horizon, n)
    speeds = vocab.manifest.max_speed_degrees
    return ImitationCommand.pack(
        posture[None, :] + ahead[:, None] * velocity[None, :],
        robot=robot,
        performer=performer,
        label=UNKNOWN,
        t0=t0,
        dt=horizon / (n - 1),
        channels=list(vocab.channels),
        clamped=False,
        max_speed=list(speeds) if speeds is not None else None,
    )
