"""MCAP recording: schemas per channel, raw MAVLink, Foxglove locations, summaries, and SIGKILL survival."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from pymavlink.dialects.v20 import common as mavlink2

from services.drone_interface.recording import (
    FlightRecorder,
    RecordingError,
    flight_segments,
    read_messages,
    segment_path,
    summarize,
)
from shared.messages import TraceRequest, VehiclePosition


def position(n: int, vehicle: str = "1") -> VehiclePosition:
    return VehiclePosition(vehicle_id=vehicle, seq=n, time_s=n * 0.1, latitude_deg=40.45 + n * 1e-6,
                           longitude_deg=-3.72, altitude_amsl_m=700.0, altitude_above_home_m=45.0,
                           velocity_ned_m_s=(1.0, 0.0, 0.0), heading_deg=10.0)


def heartbeat_frames(count: int, skip: set[int] = frozenset()) -> list[bytes]:
    mav = mavlink2.MAVLink(None, srcSystem=2, srcComponent=1)
    frames = []
    for n in range(count):
        msg = mav.heartbeat_encode(2, 12, 0, 0, 4)
        frame = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        if n not in skip:
            frames.append(frame)
    return frames


def test_round_trip_with_schemas_and_foxglove_channel(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    t0 = 1_700_000_000_000_000_000
    with FlightRecorder(path, metadata={"mission_id": "m1", "vehicle_id": "1"}) as rec:
        for n in range(100):
            rec.write_message("mds/vehicles/1/telemetry/position", position(n), t0 + n * 100_000_000)
            rec.write_location(position(n), t0 + n * 100_000_000)
        for n, frame in enumerate(heartbeat_frames(10)):
            rec.write_mavlink(frame, t0 + n * 1_000_000_000, link="udp14541", direction="rx")
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: json.loads(s.data) for s in summary.schemas.values()}
        assert "$ref" not in json.dumps(schemas["mds.VehiclePosition/1"])
        assert schemas["foxglove.LocationFix"]["title"] == "foxglove.LocationFix"
        topics = {c.topic: c.message_encoding for c in summary.channels.values()}
        assert topics == {"/bus/mds/vehicles/1/telemetry/position": "json",
                          "/vehicles/1/location": "json", "/mavlink/udp14541/rx": "mavlink"}
        counts = summary.statistics.channel_message_counts  # type: ignore[union-attr]
        assert sorted(counts.values()) == [10, 100, 100]
    decoded = [VehiclePosition.model_validate_json(m.data) for m in read_messages(path)
               if m.topic.startswith("/bus/")]
    assert decoded == [position(n) for n in range(100)]
    info = summarize(path)
    assert info.complete and info.messages == 210 and info.metadata["mission_id"] == "m1"
    assert info.duration_s == pytest.approx(9.9)
    assert all(c.sequence_gaps == 0 and c.time_gaps == 0 for c in info.channels)


def test_a_topic_keeps_its_model(tmp_path: Path) -> None:
    with FlightRecorder(tmp_path / "x.mcap") as rec:
        rec.write_message("mds/missions/m/state", position(0), 1)
        with pytest.raises(RecordingError,
                           match=r"records mds.VehiclePosition/1; refusing mds.TraceRequest/1"):
            rec.write_message("mds/missions/m/state", TraceRequest(trace_id="t", route=["x"]), 2)


def test_gaps_are_found_by_sequence_and_by_time(tmp_path: Path) -> None:
    path = tmp_path / "gaps.mcap"
    with FlightRecorder(path) as rec:
        kept = [n for n in range(50) if n not in (10, 11, 30)]
        for n in kept:
            rec.write_message("mds/vehicles/1/telemetry/position", position(n), n * 100_000_000 + (
                5_000_000_000 if n > 40 else 0))
        for n, frame in enumerate(heartbeat_frames(20, skip={5, 6, 7})):
            rec.write_mavlink(frame, n * 1_000_000_000, link="l", direction="rx")
    channels = {c.topic: c for c in summarize(path).channels}
    telemetry = channels["/bus/mds/vehicles/1/telemetry/position"]
    assert telemetry.sequence_gaps == 3
    assert telemetry.time_gaps == 1 and telemetry.max_interval_s == pytest.approx(5.1)
    assert channels["/mavlink/l/rx"].sequence_gaps == 3


WRITER = """
import sys, time
from services.drone_interface.recording import FlightRecorder
from shared.messages import VehiclePosition
rec = FlightRecorder(sys.argv[1], chunk_size=4096)
n = 0
while True:
    rec.write_message("mds/vehicles/1/telemetry/position", VehiclePosition(vehicle_id="1", seq=n,
        time_s=n*0.02, latitude_deg=40.0, longitude_deg=-3.0, altitude_amsl_m=1.0, altitude_above_home_m=1.0,
        velocity_ned_m_s=(0.0, 0.0, 0.0)), time.time_ns())
    n += 1
    if n % 200 == 0:
        rec.flush()
        print(n, flush=True)
"""


def test_recording_cut_by_sigkill_is_readable_up_to_its_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parents[3], env=dict(os.environ))
    try:
        written = 0
        deadline = time.monotonic() + 30
        while written < 3000 and time.monotonic() < deadline:
            line = proc.stdout.readline() if proc.stdout else ""
            written = int(line) if line.strip() else written
        assert written >= 3000, f"the writer wrote only {written} messages within 30 s"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    with open(path, "rb") as handle, pytest.raises(Exception):  # noqa: B017 (any reader error: no footer)
        list(make_reader(handle).iter_messages())
    info = summarize(path)
    assert not info.complete
    assert info.messages >= 2000, "every complete chunk is kept"
    seqs = [VehiclePosition.model_validate_json(m.data).seq for m in read_messages(path)]
    assert seqs == list(range(len(seqs))), "a prefix of the stream, in order, nothing corrupt"


SLOW_WRITER = """
import sys, time
from services.drone_interface.recording import FlightRecorder
from shared.messages import VehiclePosition
rec = FlightRecorder(sys.argv[1])  # 128 KiB chunks: 20 messages a second fill one in minutes
n = 0
while True:
    rec.write_message("mds/vehicles/1/telemetry/position", VehiclePosition(vehicle_id="1", seq=n,
        time_s=n*0.05, latitude_deg=40.0, longitude_deg=-3.0, altitude_amsl_m=1.0, altitude_above_home_m=1.0,
        velocity_ned_m_s=(0.0, 0.0, 0.0)), time.time_ns())
    print(n, time.time_ns(), flush=True)
    n += 1
    time.sleep(0.05)
"""


def test_a_kill_loses_at_most_the_last_second_of_a_slow_stream(tmp_path: Path) -> None:
    path = tmp_path / "slow.mcap"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_WRITER, str(path)], stdout=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parents[3], env=dict(os.environ))
    try:
        last_ns = 0
        deadline = time.monotonic() + 30
        started = None
        while time.monotonic() < deadline:
            line = proc.stdout.readline() if proc.stdout else ""
            if not line.strip():
                continue
            _, last_ns = map(int, line.split())
            started = started or time.monotonic()
            if time.monotonic() - started > 4.0:
                break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    kept = [m.log_time_ns for m in read_messages(path)]
    assert kept, "nothing of 4 s of messages was kept"
    assert (last_ns - kept[-1]) / 1e9 <= 1.5, f"the kill took {(last_ns - kept[-1]) / 1e9:.1f} s of messages"


def test_a_flight_in_segments_reads_as_one_with_the_gap_between(tmp_path: Path) -> None:
    first = tmp_path / "m__1__flight1__20261222T000000Z.mcap"
    s1 = FlightRecorder(first, metadata={"mission_id": "m"})  # cut: never finished (the process was killed)
    for n in range(20):
        s1.write_message("mds/vehicles/1/telemetry/position", position(n), 1_000_000_000 + n * 100_000_000)
    s1.flush()
    second = segment_path(first, 2)
    assert second.name == "m__1__flight1__20261222T000000Z.seg2.mcap"
    with FlightRecorder(second, metadata={"mission_id": "m", "segment": "2"}) as s2:
        for n in range(10):  # the restarted publisher numbers from 0 again: not a sequence gap
            s2.write_message("mds/vehicles/1/telemetry/position", position(n),
                             10_000_000_000 + n * 100_000_000)
    third = segment_path(first, 3)
    with FlightRecorder(third) as s3:
        s3.write_message("mds/vehicles/1/telemetry/position", position(10), 20_000_000_000)
    (tmp_path / "m__1__flight1__20261222T000000Z.segX.mcap").write_bytes(b"not a segment name")
    (tmp_path / "m__1__flight2__20261222T000000Z.seg2.mcap").write_bytes(b"another flight")

    for any_segment in (first, second, third):
        assert flight_segments(any_segment) == [first, second, third]
    assert len(list(read_messages(second))) == 31
    assert len(list(read_messages(second, whole_flight=False))) == 10
    info = summarize(third)
    assert info.path == str(first) and info.metadata == {"mission_id": "m"}
    assert info.segments == (str(first), str(second), str(third))
    assert info.complete and info.cut_segments == 1 and info.messages == 31
    assert [g.after_segment for g in info.segment_gaps] == [1, 2]
    assert info.segment_gaps[0].seconds == pytest.approx(10.0 - 2.9)
    assert info.segment_gaps[1].seconds == pytest.approx(20.0 - 10.9)
    (channel,) = info.channels
    assert channel.sequence_gaps == 0 and channel.time_gaps == 2
    assert info.duration_s == pytest.approx(19.0)
    with pytest.raises(ValueError, match="count from 1"):
        segment_path(first, 0)


def test_not_a_recording(tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.mcap"
    bogus.write_bytes(b"hello world, not mcap")
    with pytest.raises(RecordingError, match="not an MCAP recording"):
        summarize(bogus)
    with pytest.raises(RecordingError, match="no such recording"):
        summarize(tmp_path / "absent.mcap")


def test_record_info_over_a_glob_gives_one_summary_per_flight(tmp_path: Path, capsys) -> None:
    """`mds record info <state>/recordings/*.mcap` as the README writes it: a shell glob gives every file,
    later segments included; each flight is summarised once, whole."""
    import json

    from shared.cli import main

    one = tmp_path / "m__1__flight1__20261222T000000Z.mcap"
    with FlightRecorder(one, metadata={"mission_id": "m"}) as rec:
        rec.write_message("mds/vehicles/1/telemetry/position", position(0), 1_000_000_000)
    with FlightRecorder(segment_path(one, 2)) as rec:
        rec.write_message("mds/vehicles/1/telemetry/position", position(1), 3_000_000_000)
    two = tmp_path / "n__1__flight1__20261222T000000Z.mcap"
    with FlightRecorder(two, metadata={"mission_id": "n"}) as rec:
        for n in range(3):
            rec.write_message("mds/vehicles/1/telemetry/position", position(n), 5_000_000_000 + n * 10**8)
    files = sorted(str(p) for p in tmp_path.glob("*.mcap"))
    assert len(files) == 3
    assert main(["record", "info", "--json", *files]) == 0
    summaries = json.loads(capsys.readouterr().out)
    assert [(s["path"], s["messages"], len(s["segments"])) for s in summaries] == [
        (str(one), 2, 2), (str(two), 3, 1)]
    assert main(["record", "info", *files]) == 0
    text = capsys.readouterr().out
    assert text.count("complete,") == 2 and "2 segments" in text
    assert main(["record", "info", str(tmp_path / "missing.mcap")]) == 2
