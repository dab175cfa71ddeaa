"""Settings of the definition service: ``MDS_DEFINITION__<KEY>`` environment variables over the defaults."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["DefinitionSettings"]


class DefinitionSettings(BaseSettings):
    """Where the web server listens, where missions are stored, and the limits of the REST API."""

    model_config = SettingsConfigDict(env_prefix="MDS_DEFINITION__", extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    port: int = Field(default=8080, ge=0, le=65535)
    """0 picks a free port (tests)."""
    database: Path | None = None
    """The SQLite file; default ``<state_dir>/definition/missions.sqlite3``."""
    max_body_bytes: int = Field(default=1_048_576, ge=1024)
    """Requests with a larger body are refused with 413."""
    calc_timeout_s: float = Field(default=120.0, gt=0)
    notify_timeout_s: float = Field(default=5.0, gt=0)
