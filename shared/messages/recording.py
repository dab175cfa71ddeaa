"""What ``mds record info`` reports about a flight recording."""

from __future__ import annotations

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = ["ChannelSummary", "RecordingSummary"]


class ChannelSummary(MdsMessage):
    """One channel of a recording. Times are log times in Unix nanoseconds."""

    topic: str
    schema_name: str
    message_encoding: str
    messages: int = Field(ge=0)
    first_ns: int | None = None
    last_ns: int | None = None
    max_interval_s: float | None = Field(default=None, description="longest time between two messages")
    time_gaps: int = Field(ge=0, description="intervals longer than 5x the median (and 1 s)")
    sequence_gaps: int = Field(ge=0, description="messages missing by their own sequence numbers")


class RecordingSummary(MdsMessage):
    """A recording's channels, counts, duration and gaps; ``complete`` is False for a cut recording."""

    SCHEMA = "mds.RecordingSummary/1"

    path: str
    complete: bool
    metadata: dict[str, str]
    messages: int = Field(ge=0)
    duration_s: float = Field(ge=0)
    channels: tuple[ChannelSummary, ...]
