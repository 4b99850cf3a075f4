"""Key expressions: the only place the key layout is written down.

| key | what |
| --- | --- |
| ``<prefix>/performers/<id>/frames`` | frames in (one performer per key) |
| ``<prefix>/batches/frames`` | frames in, many per message, of any performers (a capture stage's tick) |
| ``<prefix>/performers/<id>/actions`` | action events out |
| ``<prefix>/performers/<id>/behaviors`` | behavior events out |
| ``<prefix>/robots/<id>/commands`` | imitation commands out |
| ``<prefix>/robots/<id>/state`` | robot state (from the robot process) |
| ``<prefix>/errors`` | rejected input reports |
| ``<prefix>/status/<instance>`` | status queryable of each service instance |
"""

from __future__ import annotations

__all__ = [
    "DEFAULT_PREFIX",
    "actions",
    "behaviors",
    "commands",
    "errors",
    "frame_batches",
    "frames",
    "performer_of",
    "robot_state",
    "status",
]

DEFAULT_PREFIX = "primitives"


def frames(prefix: str = DEFAULT_PREFIX, performer: str = "*") -> str:
    """Frames of one performer, or of all (``*``)."""
    return f"{prefix}/performers/{performer}/frames"


def frame_batches(prefix: str = DEFAULT_PREFIX) -> str:
    """Batches of frames, each frame naming its performer (:class:`~service.schemas.FrameBatch`)."""
    return f"{prefix}/batches/frames"


def actions(prefix: str = DEFAULT_PREFIX, performer: str = "*") -> str:
    """Action events of a performer."""
    return f"{prefix}/performers/{performer}/actions"


def behaviors(prefix: str = DEFAULT_PREFIX, performer: str = "*") -> str:
    """Behavior events of a performer."""
    return f"{prefix}/performers/{performer}/behaviors"


def commands(prefix: str = DEFAULT_PREFIX, robot: str = "*") -> str:
    """Imitation commands for a robot."""
    return f"{prefix}/robots/{robot}/commands"


def robot_state(prefix: str = DEFAULT_PREFIX, robot: str = "*") -> str:
    """State reports of a robot."""
    return f"{prefix}/robots/{robot}/state"


def errors(prefix: str = DEFAULT_PREFIX) -> str:
    """Rejected-input reports."""
    return f"{prefix}/errors"


def status(prefix: str = DEFAULT_PREFIX, instance: str = "*") -> str:
    """Status of a service instance."""
    return f"{prefix}/status/{instance}"


def performer_of(key: str, prefix: str = DEFAULT_PREFIX) -> str | None:
    """The performer id in a ``.../performers/<id>/...`` key, or None."""
    parts = key.split("/")
    base = prefix.split("/")
    if parts[: len(base)] != base or len(parts) < len(base) + 3 or parts[len(base)] != "performers":
        return None
    return parts[len(base) + 1]
