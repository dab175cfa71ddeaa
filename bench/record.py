"""Benchmark: messages per second the flight recorder sustains, and bytes per telemetry message on disk.

Usage: python bench/record.py [--messages 50000] [--runs 5]

Writes VehiclePosition messages as the drone interface records them (the bus channel as JSON with its
schema, plus the foxglove.LocationFix channel), zstd-chunked at 128 KiB, into a temporary file.
Prints medians; never fails on a figure.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.drone_interface.recording import FlightRecorder, summarize
from shared.messages import VehiclePosition


def positions(n: int) -> list[VehiclePosition]:
    return [VehiclePosition(vehicle_id="1", seq=k, time_s=k * 0.1, latitude_deg=40.453 + k * 1e-7,
                            longitude_deg=-3.727 - k * 1e-7, altitude_amsl_m=655.0 + (k % 300) * 0.1,
                            altitude_above_home_m=(k % 300) * 0.1, velocity_ned_m_s=(1.2, -0.4, 0.05),
                            heading_deg=float(k % 360)) for k in range(n)]


def run(messages: list[VehiclePosition], folder: Path, k: int, location: bool) -> tuple[float, int]:
    path = folder / f"bench-{k}-{location}.mcap"
    started = time.perf_counter()
    with FlightRecorder(path) as recorder:
        t0 = time.time_ns()
        for m in messages:
            now = t0 + int(m.time_s * 1e9)
            recorder.write_message("mds/vehicles/1/telemetry/position", m, now)
            if location:
                recorder.write_location(m, now)
    elapsed = time.perf_counter() - started
    assert summarize(path).messages == len(messages) * (2 if location else 1)
    return elapsed, path.stat().st_size


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=50_000)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    messages = positions(args.messages)
    raw = len(messages[0].model_dump_json())
    print(f"recorder benchmark — {platform.node()}, Python {platform.python_version()}, "
          f"{args.messages} VehiclePosition messages ({raw} B of JSON each), {args.runs} runs")
    with tempfile.TemporaryDirectory() as tmp:
        for location in (False, True):
            results = [run(messages, Path(tmp), k, location) for k in range(args.runs)]
            seconds = statistics.median(r[0] for r in results)
            size = statistics.median(r[1] for r in results)
            written = args.messages * (2 if location else 1)
            label = "bus JSON + foxglove.LocationFix" if location else "bus JSON only"
            print(f"  {label:32s} {written / seconds:10,.0f} msgs/s  {size / args.messages:6.1f} B on disk "
                  f"per position (zstd)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
