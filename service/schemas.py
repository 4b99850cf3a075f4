"""Wire messages: pydantic models with a schema version and field limits.

Every message carries ``v`` (the schema version) and ``kind``. Values are validated at the
boundary (the codec decodes, :func:`parse` validates); anything that does not fit is rejected
with a :class:`pydantic.ValidationError` that the node counts and reports.
"""

from __future__ import annotations

import hashlib
import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = [
    "SCHEMA_VERSION",
    "ActionEvent",
    "BehaviorEvent",
    "ErrorReport",
    "Frame",
    "ImitationCommand",
    "RobotState",
    "Status",
    "layout_id",
]

#: The wire schema version of this code.
SCHEMA_VERSION = 1
#: Largest number of channels a frame may carry.
MAX_CHANNELS = 512
#: Largest number of targets in one imitation command.
MAX_TARGETS = 2000

#: Why an input was rejected.
Reason = Literal["malformed", "schema", "channels", "non_finite", "too_large", "duplicate", "late", "gap", "layout"]


def layout_id(channels: list[str] | tuple[str, ...]) -> str:
    """A short id of a channel layout: frames that use it need not list their channels."""
    return hashlib.sha1("\n".join(channels).encode()).hexdigest()[:16]


PerformerId = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
Seconds = Annotated[float, Field(ge=0.0, le=1e10, allow_inf_nan=False)]


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    v: Literal[1] = 1


class Frame(_Message):
    """One frame of joint angles from a performer.

    ``layout`` names a channel layout the service knows (a vocabulary's ``layout_id``);
    otherwise ``channels`` lists the channel names, once per stream or in every frame.
    """

    kind: Literal["frame"] = "frame"
    performer: PerformerId
    seq: int = Field(ge=0, lt=2**53)
    t: Seconds
    values: list[float] = Field(min_length=1, max_length=MAX_CHANNELS)
    layout: str | None = Field(default=None, max_length=64)
    channels: list[Annotated[str, Field(max_length=64)]] | None = Field(default=None, max_length=MAX_CHANNELS)

    @field_validator("values")
    @classmethod
    def _finite(cls, values: list[float]) -> list[float]:
        bad = next((i for i, x in enumerate(values) if not math.isfinite(x)), None)
        if bad is not None:
            raise ValueError(f"values[{bad}] is not finite")
        return values


class ActionEvent(_Message):
    """An action began or ended for a performer (published on change, not per frame)."""

    kind: Literal["action"] = "action"
    performer: PerformerId
    phase: Literal["start", "end"]
    label: str = Field(max_length=128)
    unit: int = Field(ge=-1)
    confidence: float = Field(ge=0.0, le=1.0)
    start: Seconds
    end: Seconds | None = None
    seq: int = Field(ge=0)
    params: list[float] = Field(default_factory=list, max_length=64)


class BehaviorEvent(_Message):
    """Progress through a behavior over the performer's action stream."""

    kind: Literal["behavior"] = "behavior"
    performer: PerformerId
    phase: Literal["start", "progress", "end"]
    behavior: int = Field(ge=0)
    label: str = Field(max_length=512)
    progress: float = Field(ge=0.0, le=1.0)
    actions_done: int = Field(ge=0)
    confidence: float = Field(ge=0.0, le=1.0)
    start: Seconds
    end: Seconds | None = None


class ImitationCommand(_Message):
    """Desired joint trajectory for a robot: targets every ``dt`` seconds from ``t0``."""

    kind: Literal["command"] = "command"
    robot: PerformerId
    performer: PerformerId
    label: str = Field(max_length=128)
    t0: Seconds
    dt: float = Field(gt=0.0, le=1.0)
    channels: list[str] = Field(min_length=1, max_length=MAX_CHANNELS)
    targets: list[list[float]] = Field(min_length=1, max_length=MAX_TARGETS)
    clamped: bool = False

    @field_validator("targets")
    @classmethod
    def _rectangular(cls, targets: list[list[float]]) -> list[list[float]]:
        width = len(targets[0])
        for row in targets:
            if len(row) != width or not all(math.isfinite(x) for x in row):
                raise ValueError("targets must be rows of equal length with finite values")
        return targets


class RobotState(_Message):
    """What the robot process reports: its posture and tracking error."""

    kind: Literal["robot_state"] = "robot_state"
    robot: PerformerId
    t: Seconds
    positions: list[float] = Field(max_length=MAX_CHANNELS)
    tracking_error_deg: float = Field(ge=0.0)
    command_label: str | None = None


class ErrorReport(_Message):
    """A rejected input, published on the error key."""

    kind: Literal["error"] = "error"
    performer: str | None = Field(default=None, max_length=64)
    reason: Reason
    detail: str = Field(max_length=500)
    count: int = Field(ge=1)


class Status(_Message):
    """The service's health: counters overall and per performer."""

    kind: Literal["status"] = "status"
    instance: str
    uptime_s: float = Field(ge=0.0)
    frames: int = Field(ge=0)
    rejected: dict[str, int]
    performers: dict[str, dict[str, int | float | str]]
    vocabulary: str
