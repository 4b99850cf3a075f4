"""Imitation commands: the recognized action's primitive, instantiated for the robot.

The parameters come from the observed window's projection into the embedding
(:meth:`~primitives.synthesis.action.ActionPrimitive.params_of`), so the robot performs the instance
of the action nearest to what was seen; the trajectory is resampled to the robot's control rate.
"""

from __future__ import annotations

from primitives.recognize.recognizer import Decision
from primitives.segment.resampling import resample
from primitives.vocab.vocabulary import Vocabulary
from service.codec import MAX_PAYLOAD
from service.schemas import MAX_TARGETS, ImitationCommand

__all__ = ["command_for"]

# Bytes of a command besides its targets and channel names (ids, label, times), with room.
_ENVELOPE = 1024


def command_for(
    vocab: Vocabulary, decision: Decision, robot: str, performer: str, t0: float, dt: float
) -> ImitationCommand | None:
    """The command imitating ``decision``'s action, or None for unknown motion or a unit without primitive."""
    primitive = vocab.primitives.get(decision.unit) if decision.unit >= 0 else None
    if primitive is None:
        return None
    # Resampled once, from the time-normalized instances straight to the control rate.
    shape = primitive.interpolate(primitive.params_of(decision.embedding))
    n = max(2, round(shape.duration / dt))
    # Every command must fit one message: a long action is sent at a coarser step instead.
    most = min(MAX_TARGETS, (MAX_PAYLOAD - _ENVELOPE - 64 * len(vocab.channels)) // (4 * len(vocab.channels)))
    if n > most:
        n, dt = most, shape.duration / most
    return ImitationCommand.pack(
        resample(shape.trajectory, n),
        robot=robot,
        performer=performer,
        label=decision.label,
        t0=t0,
        dt=dt,
        channels=list(vocab.channels),
        clamped=shape.clamped,
    )
