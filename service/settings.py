"""Settings of the service and its clients, each written once: flags and ``PRIMITIVES_*`` come from these.

- :class:`ZenohSettings`: how a command reaches Zenoh (every command's ``--connect``, ``--listen``, ...).
- :class:`PipelineSettings`: one performer's processing.
- :class:`ServiceSettings`: everything ``primitives serve`` can be told (both of the above and
  the node's own), read from flags and from environment variables ``PRIMITIVES_<NAME>``; flags win.

The flags are made from the fields by :func:`primitives.cli.options.add_model_options`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

#: rmw_zenoh's key of every un-namespaced ``/joint_states`` topic (``service.ros2.JOINT_STATE_KEY``).
JOINT_STATE_KEY = "*/joint_states/sensor_msgs::msg::dds_::JointState_/*"

__all__ = ["PipelineSettings", "ServiceSettings", "ZenohSettings"]


class ZenohSettings(BaseModel):
    """How a command connects to Zenoh."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    connect: list[str] = Field(
        default_factory=list, description="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)"
    )
    listen: list[str] = Field(default_factory=list, description="endpoint to listen on (repeatable)")
    mode: Literal["peer", "client"] = Field(default="peer", description="zenoh session mode")
    multicast: bool = Field(default=False, description="enable multicast scouting")
    shared_memory: bool = Field(
        default=False, description="let zenoh move messages over 3 KB between local processes through shared memory"
    )
    prefix: str = Field(default="primitives", description="key prefix")
    zenoh_config: Path | None = Field(
        default=None,
        description="Zenoh configuration file (JSON5: TLS, access control, authentication, ...); "
        "the flags given are applied over it (default: $ZENOH_CONFIG when set)",
    )


class PipelineSettings(BaseModel):
    """Settings of a performer's processing."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    robot: str = Field(default="adonis", description="robot id for imitation commands")
    control_dt: float = Field(default=0.01, gt=0, le=0.1, description="seconds between a command's targets")
    reorder: int = Field(default=4, ge=0, le=64, description="frames that may arrive early and wait")
    max_bridge: int = Field(default=12, ge=0, le=240, description="longest gap bridged by the filter, frames")
    max_abs_angle: float = Field(
        default=1e5, gt=0.0, le=1e12, description="frames with a joint angle beyond this many degrees are refused"
    )
    recognize_on: Literal["measured", "filtered"] = Field(default="measured", description="angles the recognizer sees")
    commands: bool = Field(default=True, description="publish imitation commands")
    phase_aligned: bool = Field(
        default=True, description="start a command where the performer is within the action, not at its start"
    )
    anchor_seconds: float = Field(
        default=2.0, ge=0.0, le=10.0,
        description="a command starts at the observed posture, fading to the primitive over this long (0: off)",
    )  # fmt: skip
    resync_seconds: float = Field(
        default=0.1, ge=0.0, le=60.0, description="a new command this often while an action goes on (0: on change)"
    )
    unknown_motion: Literal["hold", "mirror"] = Field(
        default="mirror",
        description="while the motion is unknown the robot copies the performer's posture (mirror) or holds still",
    )


class ServiceSettings(ZenohSettings, PipelineSettings, BaseSettings):
    """Everything ``primitives serve`` can be told; environment variables ``PRIMITIVES_<NAME>``.

    Lists (``connect``, ``listen``) take JSON in the environment, e.g.
    ``PRIMITIVES_CONNECT='["tcp/router:7447"]'``.
    """

    model_config = SettingsConfigDict(env_prefix="PRIMITIVES_", extra="ignore", frozen=True)

    vocab: Path | None = Field(default=None, description="vocabulary file (env PRIMITIVES_VOCAB)")
    instance: str = Field(default="service-0", description="instance name for the status key")
    performers: str = Field(default="*", description="key-expression chunk of the performers this instance owns")
    imitate: str = Field(
        default="*",
        pattern=r"^[A-Za-z0-9_.*$-]{1,64}$",
        description="key-expression chunk of the performers whose actions are imitated: commands are built "
        "for them only, and only while a robot subscribes to the commands",
    )
    shard: str | None = Field(
        default=None, pattern=r"^\d+/\d+$", description="i/n: own the performers whose hash is i modulo n"
    )
    queue: int = Field(default=100_000, ge=100, description="frames that may wait for the worker")
    queue_bytes: int = Field(
        default=64 * 1024 * 1024, ge=65_536, description="bytes of payload that may wait for the worker"
    )
    performer_queue: int = Field(default=16_384, ge=16, description="frames of one performer that may wait")
    performer_queue_bytes: int = Field(
        default=8 * 1024 * 1024, ge=65_536, description="bytes of one performer's payloads that may wait"
    )
    max_performers: int = Field(default=1000, ge=1, description="performers live at once; more are refused")
    round_frames: int = Field(
        default=32,
        ge=1,
        le=1024,
        description="frames of different performers the worker takes at once, their decisions made together "
        "(1: one frame at a time)",
    )
    new_performers_per_s: float = Field(
        default=200.0, gt=0.0, description="new performers admitted per second at most (burst: as many)"
    )
    idle_seconds: float = Field(
        default=30.0, ge=0.0, description="a performer silent this long is evicted, its actions ended (0: never)"
    )
    rehearse_seconds: float = Field(
        default=0.002,
        ge=0.0,
        le=0.05,
        description="an idle worker rehearses one decision on a throwaway performer this long before a live "
        "performer's next decision frame is due, so that it finds the caches warm (0: off)",
    )
    max_layouts: int = Field(
        default=64, ge=1, le=100_000, description="channel layouts (and JointState name lists) remembered at most"
    )
    max_layouts_per_performer: int = Field(
        default=4,
        ge=1,
        le=100_000,
        description="of those, held by one performer at most (its least recently used let go); a layout is "
        "freed when its last performer is evicted",
    )
    drain_seconds: float = Field(
        default=5.0, ge=0.0, le=600.0, description="at shutdown, seconds to finish queued frames before dropping them"
    )
    status_page: int = Field(default=50, ge=1, le=200, description="performers per status reply")
    ros2_joint_states: str | None = Field(
        default=None,
        description="also take CDR sensor_msgs/JointState frames on this key expression "
        f"(the flag alone: rmw_zenoh's {JOINT_STATE_KEY})",
        json_schema_extra={"flag_const": JOINT_STATE_KEY},
    )
    ros2_performer: str = Field(
        default="ros2",
        pattern=r"^(key:\d{1,2}|[A-Za-z0-9_.-]{1,64})$",
        description="performer id of JointState frames; key:N takes the key's N-th chunk (0-based), "
        "e.g. key:1 for the namespace of 0/<ns>/joint_states/...",
    )
    ros2_joint_map: Path | None = Field(
        default=None, description="JSON object: JointState names to channels ('<bone> <dof>') or null to ignore"
    )
    ros2_seq: Literal["auto", "stamp", "attachment"] = Field(
        default="auto",
        description="JointState sequence numbers from rmw_zenoh's attachment, from the header stamp "
        "(round(stamp x fps)), or auto: the attachment when there is one",
    )
    log_json: bool = Field(default=False, description="structured (JSON) log lines")

    def pipeline(self) -> PipelineSettings:
        """The performer-processing part."""
        return PipelineSettings(**self.model_dump(include=set(PipelineSettings.model_fields)))

    def zenoh(self) -> ZenohSettings:
        """The Zenoh part, with only the fields that were given marked as set (a configuration
        file keeps what no flag or variable changed)."""
        return ZenohSettings(**self.model_dump(include=self.model_fields_set & set(ZenohSettings.model_fields)))
