"""Settings of the service process: flags and environment (``PRIMITIVES_*``), read in one place."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["ServiceSettings"]


class ServiceSettings(BaseSettings):
    """Everything ``primitives serve`` can be told; environment variables ``PRIMITIVES_<NAME>``.

    Lists (``connect``, ``listen``) take JSON in the environment, e.g.
    ``PRIMITIVES_CONNECT='["tcp/router:7447"]'``.
    """

    model_config = SettingsConfigDict(env_prefix="PRIMITIVES_", extra="ignore")

    vocab: Path | None = None
    prefix: str = "primitives"
    mode: Literal["peer", "client"] = "peer"
    connect: list[str] = Field(default_factory=list)
    listen: list[str] = Field(default_factory=list)
    multicast: bool = False
    shared_memory: bool = False
    instance: str = "service-0"
    performers: str = Field(default="*", description="key-expression chunk of the performers this instance owns")
    shard: str | None = Field(default=None, pattern=r"^\d+/\d+$", description="'i/n': own performers hashing to i of n")
    robot: str = "adonis"
    control_dt: float = Field(default=0.01, gt=0, le=0.1)
    reorder: int = Field(default=4, ge=0, le=64)
    max_bridge: int = Field(default=12, ge=0, le=240)
    recognize_on: Literal["measured", "filtered"] = "measured"
    commands: bool = True
    queue: int = Field(default=100_000, ge=100)
    log_json: bool = False
