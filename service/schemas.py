"""Wire messages: pydantic models with a schema version and field limits.

Every message carries ``v`` (the schema version) and ``kind``. Values are validated at the
boundary (the codec decodes, :func:`parse` validates); anything that does not fit is rejected
with a :class:`pydantic.ValidationError` that the node counts and reports.
"""

from __future__ import annotations

import hashlib
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = [
    "SCHEMA_VERSION",
    "ActionEvent",
    "BehaviorEvent",
    "ErrorReport",
    "Frame",
    "FrameBatch",
    "ImitationCommand",
    "RobotState",
    "Status",
    "layout_id",
]

#: The wire schema version of this code.
SCHEMA_VERSION = 2
#: Largest number of channels a frame may carry.
MAX_CHANNELS = 512
#: Most frames in one :class:`FrameBatch`.
MAX_BATCH = 1024
#: Largest number of targets in one imitation command.
MAX_TARGETS = 2000
#: How command targets are packed: little-endian float32.
TARGET_DTYPE = np.dtype("<f4")

#: Why an input was rejected.
Reason = Literal[
    "malformed", "schema", "channels", "non_finite", "out_of_range", "too_large", "duplicate", "late", "gap", "layout",
    "overload", "capacity", "rate", "shutdown", "cdr", "joint_names", "joint_lengths",
]  # fmt: skip


def layout_id(channels: list[str] | tuple[str, ...]) -> str:
    """A short id of a channel layout: frames that use it need not list their channels."""
    return hashlib.sha1("\n".join(channels).encode()).hexdigest()[:16]


#: What a performer or robot id may be: one Zenoh key chunk of letters, digits, ``_``, ``.``, ``-``.
PERFORMER_ID = r"^[A-Za-z0-9_.-]{1,64}$"
PerformerId = Annotated[str, Field(min_length=1, max_length=64, pattern=PERFORMER_ID)]
Seconds = Annotated[float, Field(ge=0.0, le=1e10, allow_inf_nan=False)]
#: A finite number (NaN and infinities are refused by the validator itself, in compiled code).
Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    v: Literal[2] = 2

    @field_validator("v", mode="before")
    @classmethod
    def _integer_version(cls, value: object) -> object:
        # A Literal compares by equality, so 2.0 (and True for 1) would pass: the version is an
        # integer on the wire, like every integer field (strict validation refuses 3.0 for seq).
        if type(value) is not int:
            raise ValueError(f"the schema version is the integer {SCHEMA_VERSION}, got {value!r}")
        return value


class Frame(_Message):
    """One frame of joint angles from a performer.

    ``layout`` names a channel layout the service knows (a vocabulary's ``layout_id``);
    otherwise ``channels`` lists the channel names, once per stream or in every frame.
    """

    kind: Literal["frame"] = "frame"
    performer: PerformerId
    seq: int = Field(ge=0, lt=2**53)
    t: Seconds
    values: list[Finite] = Field(min_length=1, max_length=MAX_CHANNELS)
    layout: str | None = Field(default=None, max_length=64)
    channels: list[Annotated[str, Field(max_length=64)]] | None = Field(default=None, max_length=MAX_CHANNELS)


class FrameBatch(_Message):
    """Frames of any performers in one message: what a capture stage has at one tick.

    The service takes each frame as if it had come on its performer's own key, and refuses a
    bad frame of a batch alone (counted by reason), not the rest.
    """

    kind: Literal["frames"] = "frames"
    frames: list[Frame] = Field(min_length=1, max_length=MAX_BATCH)


class ActionEvent(_Message):
    """An action began or ended for a performer (published on change, not per frame).

    ``seq`` is the frame at which the change was reported; ``start`` (and ``end`` of an end
    event) are the decoder's boundaries, up to its lag earlier, and ``start_seq`` is the frame
    of the start.

    ``revise`` (only from a vocabulary whose decoder is ``segments``): the decoder's best path
    now places the performer's actions differently within its revision lag. From ``start_seq``
    on, the action is ``label`` (a unit's label without its ``#n``; ``unit`` one of its units,
    -1 for unknown): whatever was published from that frame on is withdrawn. Several revise
    events of one frame follow in order, each from its own ``start_seq``; the last is the
    action in progress. A revision ends nothing: no end event is published for a withdrawn
    action.
    """

    kind: Literal["action"] = "action"
    performer: PerformerId
    phase: Literal["start", "end", "revise"]
    label: str = Field(max_length=128)
    unit: int = Field(ge=-1)
    confidence: float = Field(ge=0.0, le=1.0)
    start: Seconds
    end: Seconds | None = None
    seq: int = Field(ge=0)
    start_seq: int | None = Field(default=None, ge=0)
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
    """Desired joint trajectory for a robot: ``n_targets`` rows of targets every ``dt`` seconds from ``t0``.

    ``targets`` holds the rows packed as little-endian float32, row after row, one column per
    channel (degrees): a few bytes per value to build, send and read, where a list of lists
    costs a Python object per value. Build with :meth:`pack`, read with :meth:`array`.
    """

    kind: Literal["command"] = "command"
    robot: PerformerId
    performer: PerformerId
    label: str = Field(max_length=128)
    t0: Seconds
    dt: float = Field(gt=0.0, le=1.0)
    channels: list[str] = Field(min_length=1, max_length=MAX_CHANNELS)
    n_targets: int = Field(ge=1, le=MAX_TARGETS)
    targets: bytes = Field(max_length=4 * MAX_TARGETS * MAX_CHANNELS)
    clamped: bool = False
    #: Largest speed of each channel the robot should move at (degrees/s): the training motion's.
    max_speed: list[Annotated[float, Field(ge=0.0, allow_inf_nan=False)]] | None = Field(
        default=None, max_length=MAX_CHANNELS
    )

    @model_validator(mode="after")
    def _shape(self) -> ImitationCommand:
        if self.max_speed is not None and len(self.max_speed) != len(self.channels):
            raise ValueError(f"max_speed has {len(self.max_speed)} entries for {len(self.channels)} channels")
        expected = 4 * self.n_targets * len(self.channels)
        if len(self.targets) != expected:
            raise ValueError(
                f"targets has {len(self.targets)} bytes, expected {expected} "
                f"({self.n_targets} rows of {len(self.channels)} float32)"
            )
        if not np.isfinite(np.frombuffer(self.targets, dtype=TARGET_DTYPE)).all():
            raise ValueError("targets must be finite numbers")
        return self

    @classmethod
    def pack(cls, targets: np.ndarray, **fields: object) -> ImitationCommand:
        """A command from target rows (n_targets, n_channels) and the other fields."""
        targets = np.asarray(targets)
        if targets.ndim != 2:
            raise ValueError(f"targets must be (n_targets, n_channels), got shape {targets.shape}")
        return cls(n_targets=targets.shape[0], targets=targets.astype(TARGET_DTYPE).tobytes(), **fields)  # type: ignore[arg-type]

    def array(self) -> np.ndarray:
        """The target rows, (n_targets, n_channels) float64 degrees."""
        rows = np.frombuffer(self.targets, dtype=TARGET_DTYPE)
        return rows.reshape(self.n_targets, len(self.channels)).astype(np.float64)


class RobotState(_Message):
    """What the robot process reports: its posture and tracking error."""

    kind: Literal["robot_state"] = "robot_state"
    robot: PerformerId
    t: Seconds
    positions: list[Finite] = Field(max_length=MAX_CHANNELS)
    tracking_error_deg: float = Field(ge=0.0)
    command_label: str | None = None
    #: Against the performer's frames, when the robot receives them (:mod:`models.fidelity`), over
    #: the last ``imitation_seconds``: RMS at the best lag, that lag, and the share of frames with
    #: every joint within 10 degrees.
    imitation_rms_deg: float | None = Field(default=None, ge=0.0)
    imitation_lag_s: float | None = Field(default=None, ge=0.0)
    imitation_within_10deg: float | None = Field(default=None, ge=0.0, le=1.0)
    imitation_seconds: float | None = Field(default=None, ge=0.0)


class ErrorReport(_Message):
    """A rejected input, published on the error key."""

    kind: Literal["error"] = "error"
    performer: str | None = Field(default=None, max_length=64)
    reason: Reason
    detail: str = Field(max_length=500)
    count: int = Field(ge=1)


class Status(_Message):
    """The service's health: counters overall, and per performer for one page of performers.

    ``frames`` (accepted) and ``rejected`` count everything since start, evicted performers
    included; a frame refused as a duplicate or late counts in ``rejected`` only.
    ``performers`` holds at most one page: by default the performers with the most frames; the
    queries ``status?page=N`` (by id, from 0, of ``pages``) and ``status?performer=ID`` pick others.
    """

    kind: Literal["status"] = "status"
    instance: str
    uptime_s: float = Field(ge=0.0)
    frames: int = Field(ge=0)
    rejected: dict[str, int]
    performers: dict[str, dict[str, int | float | str]]
    vocabulary: str
    n_performers: int = Field(default=0, ge=0, description="performers known now (live or with rejections)")
    performers_evicted: int = Field(default=0, ge=0, description="performers evicted after going idle")
    page: int | None = Field(default=None, ge=0, description="the page of performers shown, None for the top ones")
    pages: int = Field(default=1, ge=1, description="pages of performers by id")
    latency_ms: dict[str, dict[str, float]] = Field(
        default_factory=dict,
        description="per event kind, a frame's arrival to its event's publication: p50, p99, max, n (recent events)",
    )
    rehearsals: int = Field(
        default=0, ge=0, description="decisions rehearsed on a throwaway performer while the worker was idle"
    )
    channels: list[str] | None = Field(
        default=None,
        max_length=MAX_CHANNELS,
        description="the vocabulary's channels, in order: the layout of frames sent by its layout id",
    )
