"""Flight recordings in MCAP: every bus message of a flight, the raw MAVLink stream, and Foxglove positions.

Channels:

* ``/bus/<key expression>`` — MDS messages as JSON; the channel's schema is the model's JSON Schema
  (``$ref`` inlined, as Foxglove needs), registered the first time the topic appears. A topic keeps its
  model: writing another model on it raises :class:`RecordingError`.
* ``/mavlink/<link>/<rx|tx>`` — raw MAVLink frames, message encoding ``mavlink``, no schema.
* ``/vehicles/<id>/location`` — ``foxglove.LocationFix`` (JSON), so Foxglove shows the track on a map.

Files are chunked (128 KiB, or one second of messages, whichever comes first) and zstd-compressed. A
recording cut by SIGKILL has no footer; :func:`summarize` and :func:`read_messages` stream it and keep
every complete chunk, so a kill loses at most the last second.

A flight taken back by a restarted drone interface goes on in a new *segment*: the first file is
``<name>.mcap``, the next ``<name>.seg2.mcap``, ``<name>.seg3.mcap``, ... beside it
(:func:`segment_path`). :func:`read_messages` and :func:`summarize`, given any segment, read the whole
flight: every segment in order, with the time between them reported as a gap.
"""

from __future__ import annotations

import itertools
import json
import re
import statistics
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from shared.errors import MdsError
from shared.messages.base import MdsMessage
from shared.messages.recording import ChannelSummary, RecordingSummary, SegmentGap
from shared.messages.telemetry import VehiclePosition

__all__ = [
    "LOCATION_FIX_SCHEMA",
    "FlightRecorder",
    "RecordedMessage",
    "RecordingError",
    "flight_segments",
    "read_messages",
    "segment_path",
    "summarize",
]


class RecordingError(MdsError, ValueError):
    """A recording could not be written or read as asked."""


LOCATION_FIX_SCHEMA: dict[str, Any] = {
    "title": "foxglove.LocationFix",
    "description": "A navigation satellite fix for any Global Navigation Satellite System",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}
        },
        "frame_id": {"type": "string"},
        "latitude": {"type": "number", "description": "Latitude in degrees"},
        "longitude": {"type": "number", "description": "Longitude in degrees"},
        "altitude": {"type": "number", "description": "Altitude in meters"},
        "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9},
        "position_covariance_type": {"type": "integer"},
    },
}


@dataclass
class _ChannelState:
    channel_id: int
    schema_name: str
    sequence: int = 0


class FlightRecorder:
    """Write one flight to an MCAP file. Use as a context manager so the file is always finished."""

    def __init__(
        self,
        path: Path | str,
        *,
        metadata: dict[str, str] | None = None,
        chunk_size: int = 128 * 1024,
        compression: str = "zstd",
        max_chunk_age_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self._max_chunk_age_s = max_chunk_age_s
        self._chunk_started: float | None = None
        try:
            kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
            kind = kinds[compression]
        except KeyError:
            raise RecordingError(f"compression: unknown {compression!r}; use zstd, lz4 or none") from None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kind)
        self._writer.start(profile="", library="mds")
        if metadata:
            self._writer.add_metadata("mds", {k: str(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _ChannelState] = {}
        self._closed = False
        self.messages = 0

    def __enter__(self) -> FlightRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _channel(
        self, topic: str, schema_name: str, schema: Callable[[], dict[str, Any]] | None, encoding: str
    ) -> _ChannelState:
        """The channel of ``topic``; its schema (built only for a new one) is registered once per name."""
        state = self._channels.get(topic)
        if state is not None:
            if state.schema_name != schema_name:
                raise RecordingError(f"topic {topic} records {state.schema_name}; "
                                     f"refusing {schema_name} on it")
            return state
        schema_id = 0
        if schema is not None:
            schema_id = self._schemas.get(schema_name, 0)
            if not schema_id:
                schema_id = self._writer.register_schema(
                    name=schema_name, encoding="jsonschema", data=json.dumps(schema()).encode()
                )
                self._schemas[schema_name] = schema_id
        channel_id = self._writer.register_channel(topic=topic, message_encoding=encoding,
                                                   schema_id=schema_id)
        state = _ChannelState(channel_id, schema_name)
        self._channels[topic] = state
        return state

    def _add(self, state: _ChannelState, log_time_ns: int, data: bytes, publish_time_ns: int | None) -> None:
        if self._closed:
            raise RecordingError(f"recording {self.path} is closed")
        self._writer.add_message(
            channel_id=state.channel_id,
            log_time=log_time_ns,
            data=data,
            publish_time=publish_time_ns if publish_time_ns is not None else log_time_ns,
            sequence=state.sequence,
        )
        state.sequence += 1
        self.messages += 1
        now = time.monotonic()
        if self._chunk_started is None:
            self._chunk_started = now
        elif now - self._chunk_started >= self._max_chunk_age_s:
            self.flush()  # what a kill can take is at most this chunk

    def flush(self) -> None:
        """Finish the chunk in progress and write it out (the file stays open)."""
        self._writer.flush()
        self._chunk_started = None

    def write_message(
        self, key_expr: str, message: MdsMessage, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Record a bus message received on ``key_expr``."""
        model = type(message)
        if not model.SCHEMA:
            raise RecordingError(f"{model.__qualname__} has no schema id and cannot be recorded")
        state = self._channel(f"/bus/{key_expr}", model.SCHEMA, model.json_schema, "json")
        self._add(state, log_time_ns, message.model_dump_json().encode(), publish_time_ns)

    def write_mavlink(self, frame: bytes, log_time_ns: int, *, link: str, direction: str) -> None:
        """Record one raw MAVLink frame as received (``rx``) or sent (``tx``) on ``link``."""
        if direction not in ("rx", "tx"):
            raise RecordingError(f"direction must be rx or tx, not {direction!r}")
        state = self._channel(f"/mavlink/{link}/{direction}", "mavlink", None, "mavlink")
        self._add(state, log_time_ns, bytes(frame), None)

    def write_location(self, position: VehiclePosition, log_time_ns: int) -> None:
        """Record a position as ``foxglove.LocationFix`` (altitude above mean sea level)."""
        state = self._channel(f"/vehicles/{position.vehicle_id}/location", "foxglove.LocationFix",
                              lambda: LOCATION_FIX_SCHEMA, "json")
        fix = {
            "timestamp": {"sec": log_time_ns // 1_000_000_000, "nsec": log_time_ns % 1_000_000_000},
            "frame_id": f"vehicle_{position.vehicle_id}",
            "latitude": position.latitude_deg,
            "longitude": position.longitude_deg,
            "altitude": position.altitude_amsl_m,
            "position_covariance": [0.0] * 9,
            "position_covariance_type": 0,
        }
        self._add(state, log_time_ns, json.dumps(fix).encode(), None)

    def close(self) -> None:
        """Finish the file (summary, footer) and close it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()


@dataclass(frozen=True)
class RecordedMessage:
    topic: str
    schema_name: str
    message_encoding: str
    log_time_ns: int
    sequence: int
    data: bytes


@dataclass
class _Reading:
    complete: bool = False
    metadata: dict[str, str] = field(default_factory=dict)


_MAGIC = b"\x89MCAP0\r\n"


def _stream(path: Path, reading: _Reading) -> Iterator[RecordedMessage]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(path, "rb") as handle:
        if handle.read(len(_MAGIC)) != _MAGIC:
            raise RecordingError(f"{path}: not an MCAP recording (bad magic bytes)")
        handle.seek(0)
        reader = StreamReader(handle, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    reading.metadata.update(record.metadata)
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    schema = schemas.get(channel.schema_id)
                    yield RecordedMessage(channel.topic, schema.name if schema else channel.message_encoding,
                                          channel.message_encoding, record.log_time, record.sequence,
                                          record.data)
                elif isinstance(record, Footer):
                    reading.complete = True
        except (McapError, EndOfFile, EOFError, ValueError, KeyError, OSError, struct.error):
            return  # a cut recording: keep everything up to the last complete chunk
        except Exception as exc:  # zstd/lz4 raise their own errors on a truncated chunk
            if type(exc).__module__.split(".")[0] in ("zstandard", "lz4", "_zstd"):
                return
            raise


_SEGMENT = re.compile(r"^(?P<stem>.+)\.seg(?P<n>[0-9]+)$")


def segment_path(first: Path | str, segment: int) -> Path:
    """The file of segment ``segment`` (1 = ``first`` itself) of the flight recorded first in ``first``."""
    first = Path(first)
    if segment < 1:
        raise ValueError(f"segment {segment}: segments count from 1")
    return first if segment == 1 else first.with_name(f"{first.stem}.seg{segment}{first.suffix}")


def flight_segments(path: Path | str) -> list[Path]:
    """Every segment of the flight that ``path`` (any of its segments) belongs to, first to last."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    match = _SEGMENT.match(path.stem)
    first = path.with_name(f"{match['stem']}{path.suffix}") if match else path
    numbered = []
    for candidate in first.parent.glob(f"{_glob_escape(first.stem)}.seg*{first.suffix}"):
        found = _SEGMENT.match(candidate.stem)
        if found and found["stem"] == first.stem and candidate.is_file():
            numbered.append((int(found["n"]), candidate))
    return ([first] if first.is_file() else []) + [p for _, p in sorted(numbered)]


def _glob_escape(text: str) -> str:
    """``text`` with the glob wildcards quoted."""
    return re.sub(r"([*?\[])", r"[\1]", text)


def read_messages(path: Path | str, *, whole_flight: bool = True) -> Iterator[RecordedMessage]:
    """Every message of a recording in file order, also from a recording cut before it was finished;
    with ``whole_flight`` every segment of its flight in turn (:func:`flight_segments`)."""
    segments = flight_segments(path) if whole_flight else [Path(path)]
    if not segments[0].is_file():
        raise RecordingError(f"{segments[0]}: no such recording")
    for segment in segments:
        yield from _stream(segment, _Reading())


def _mavlink_seq(frame: bytes) -> tuple[tuple[int, int], int] | None:
    """((system id, component id), sequence byte) of a MAVLink 1 or 2 frame."""
    if len(frame) >= 10 and frame[0] == 0xFD:
        return (frame[5], frame[6]), frame[4]
    if len(frame) >= 6 and frame[0] == 0xFE:
        return (frame[3], frame[4]), frame[2]
    return None


def summarize(path: Path | str) -> RecordingSummary:
    """Channels, message counts, duration and gaps of a flight's recording (complete or cut), over all
    its segments; a sequence that starts again in a later segment (a restarted publisher) is no gap."""
    segments = flight_segments(path)
    readings = [_Reading() for _ in segments]
    times: dict[str, list[int]] = {}
    info: dict[str, tuple[str, str]] = {}
    seq_gaps: dict[str, int] = {}
    last_seq: dict[tuple[str, Any], int] = {}
    bounds: list[tuple[int, int] | None] = []

    def messages() -> Iterator[RecordedMessage]:
        for segment, reading in zip(segments, readings, strict=True):
            first = last = None
            for msg in _stream(segment, reading):
                first = msg.log_time_ns if first is None else min(first, msg.log_time_ns)
                last = msg.log_time_ns if last is None else max(last, msg.log_time_ns)
                yield msg
            bounds.append(None if first is None or last is None else (first, last))
            last_seq.clear()

    for msg in messages():
        times.setdefault(msg.topic, []).append(msg.log_time_ns)
        info.setdefault(msg.topic, (msg.schema_name, msg.message_encoding))
        gaps = seq_gaps.setdefault(msg.topic, 0)
        stream: tuple[str, Any] | None = None
        seq: int | None = None
        modulo = 0
        if msg.message_encoding == "mavlink":
            parsed = _mavlink_seq(msg.data)
            if parsed is not None:
                stream, seq, modulo = (msg.topic, parsed[0]), parsed[1], 256
        elif msg.message_encoding == "json" and b'"seq"' in msg.data:
            value = json.loads(msg.data).get("seq")
            if isinstance(value, int):
                stream, seq = (msg.topic, None), value
        if stream is not None and seq is not None:
            previous = last_seq.get(stream)
            if previous is not None:
                step = (seq - previous) % modulo if modulo else seq - previous
                if step > 1:
                    gaps += step - 1
            last_seq[stream] = seq
        seq_gaps[msg.topic] = gaps
    channels = []
    for topic in sorted(times):
        stamps = times[topic]
        intervals = [(b - a) / 1e9 for a, b in itertools.pairwise(stamps)]
        median = statistics.median(intervals) if intervals else 0.0
        threshold = max(5 * median, 1.0)
        channels.append(ChannelSummary(
            topic=topic, schema_name=info[topic][0], message_encoding=info[topic][1], messages=len(stamps),
            first_ns=min(stamps), last_ns=max(stamps),
            max_interval_s=max(intervals) if intervals else None,
            time_gaps=sum(1 for i in intervals if i > threshold), sequence_gaps=seq_gaps[topic],
        ))
    all_first = [c.first_ns for c in channels if c.first_ns is not None]
    all_last = [c.last_ns for c in channels if c.last_ns is not None]
    duration = (max(all_last) - min(all_first)) / 1e9 if all_first else 0.0
    segment_gaps: list[SegmentGap] = []  # (``gaps`` counted sequence gaps above)
    for k, (before, after) in enumerate(itertools.pairwise(bounds), start=1):
        if before is not None and after is not None:
            segment_gaps.append(SegmentGap(after_segment=k, from_ns=before[1], to_ns=after[0],
                                           seconds=max(0.0, (after[0] - before[1]) / 1e9)))
    return RecordingSummary(path=str(segments[0]), complete=readings[-1].complete,
                            metadata=readings[0].metadata, messages=sum(c.messages for c in channels),
                            duration_s=duration, channels=tuple(channels),
                            segments=tuple(str(p) for p in segments),
                            cut_segments=sum(1 for r in readings if not r.complete),
                            segment_gaps=tuple(segment_gaps))
