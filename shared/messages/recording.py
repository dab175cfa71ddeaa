"""What ``mds record info`` reports about a flight recording."""

from __future__ import annotations

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = ["ChannelSummary", "RecordingSummary", "SegmentGap"]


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


class SegmentGap(MdsMessage):
    """Time between two segments of one flight's recording: the drone interface was down (restarted)."""

    after_segment: int = Field(ge=1, description="the segment the gap follows (1 = the first)")
    from_ns: int
    to_ns: int
    seconds: float = Field(ge=0)


class RecordingSummary(MdsMessage):
    """A flight recording's channels, counts, duration and gaps, over all its segments.

    A flight whose drone interface was restarted is recorded in several segments (files), the first
    one ``path``; ``complete`` says the last segment was finished (the earlier ones end where the process
    died: ``cut_segments``), ``segment_gaps`` how long nobody recorded. ``metadata`` is the first
    segment's."""

    SCHEMA = "mds.RecordingSummary/2"

    path: str
    complete: bool
    metadata: dict[str, str]
    messages: int = Field(ge=0)
    duration_s: float = Field(ge=0)
    channels: tuple[ChannelSummary, ...]
    segments: tuple[str, ...] = Field(default=(), description="every segment's file, in order")
    cut_segments: int = Field(default=0, ge=0, description="segments not finished (no footer)")
    segment_gaps: tuple[SegmentGap, ...] = ()
