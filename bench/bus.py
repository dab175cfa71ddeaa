"""Benchmark of the MDS bus between two processes: request/reply latency and one-way throughput.

Usage: python bench/bus.py [--requests 5000] [--messages 100000]

A server process (this script with --role server) serves an echo queryable and counts validated
telemetry messages; this process is the client. Both join over tcp/127.0.0.1 through an MDS router
process, as services do under `mds up`. Prints a table; never fails on a figure (targets are quoted
beside the figures: p99 round trip < 2 ms, >= 20,000 validated messages/s one way).
"""

from __future__ import annotations

import argparse
import os
import platform
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from shared.bus import keys
from shared.bus.zenoh_bus import open_bus
from shared.config import BusSettings
from shared.messages import TraceHop, TraceReply, TraceRequest, VehiclePosition
from shared.messages.base import MdsMessage


class BenchCount(MdsMessage):
    SCHEMA = "mds.BenchCount/1"
    received: int
    invalid: int
    first_s: float
    last_s: float


def settings_for(endpoint: str) -> BusSettings:
    return BusSettings(mode="client", router_endpoints=[endpoint], request_timeout_s=5.0)


def server(endpoint: str) -> int:
    counts = {"n": 0, "first": 0.0, "last": 0.0}
    lock = threading.Lock()
    with open_bus(settings_for(endpoint)) as bus:
        bus.serve(keys.bench("echo"), TraceRequest, lambda r: TraceReply(trace_id=r.trace_id, hops=r.hops))

        def on_position(_key: str, _msg: VehiclePosition) -> None:
            now = time.perf_counter()
            with lock:
                if counts["n"] == 0:
                    counts["first"] = now
                counts["n"] += 1
                counts["last"] = now

        def report(_: TraceRequest) -> BenchCount:
            with lock:
                reply = BenchCount(
                    received=int(counts["n"]),
                    invalid=bus.stats.invalid,
                    first_s=counts["first"],
                    last_s=counts["last"],
                )
                counts.update(n=0, first=0.0, last=0.0)
            return reply

        for qos in keys.Qos:
            bus.subscribe(keys.bench(f"telemetry-{qos.value}", qos), VehiclePosition, on_position)
        bus.serve(keys.bench("count"), TraceRequest, report)
        bus.announce(keys.bench("server"))
        sys.stdin.read()  # the client closes our stdin to stop us
    return 0


def position(n: int) -> VehiclePosition:
    return VehiclePosition(
        vehicle_id="1",
        seq=n,
        time_s=n * 0.02,
        latitude_deg=40.4521,
        longitude_deg=-3.7265,
        altitude_amsl_m=700.5,
        altitude_above_home_m=20.5,
        velocity_ned_m_s=(1.5, -0.2, 0.1),
        heading_deg=90.0,
    )


def client(n_requests: int, n_messages: int) -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    env = dict(os.environ, MDS_BUS__ROUTER_ENDPOINTS=f'["{endpoint}"]', MDS_LOG__LEVEL="WARNING")
    router = subprocess.Popen([sys.executable, "-m", "shared.bus.router"], env=env, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    srv = subprocess.Popen(
        [sys.executable, __file__, "--role", "server", "--endpoint", endpoint], stdin=subprocess.PIPE, env=env
    )
    rows: list[tuple[str, str, str]] = []
    try:
        with open_bus(settings_for(endpoint)) as bus:
            deadline = time.monotonic() + 20
            while not bus.alive(keys.bench("server")):
                if time.monotonic() > deadline:
                    raise SystemExit("the benchmark server did not come up within 20 s")
                time.sleep(0.05)
            hop = TraceHop(service="definition", instance="main", pid=1, received_unix_ns=1, detail="bench")
            request = TraceRequest(trace_id="rtt", route=["definition"], hops=[hop])
            for _ in range(200):  # warm-up
                bus.request(keys.bench("echo"), request, TraceReply)
            latencies = []
            for _ in range(n_requests):
                t0 = time.perf_counter()
                bus.request(keys.bench("echo"), request, TraceReply)
                latencies.append(time.perf_counter() - t0)
            latencies.sort()
            p50 = latencies[len(latencies) // 2] * 1e3
            p99 = latencies[int(len(latencies) * 0.99)] * 1e3
            rows.append(("request/reply round trip p50", f"{p50:.3f} ms", ""))
            rows.append(("request/reply round trip p99", f"{p99:.3f} ms", "target < 2 ms"))
            rows.append(("request/reply mean", f"{statistics.fmean(latencies) * 1e3:.3f} ms", ""))

            messages = [position(n) for n in range(n_messages)]
            for qos in (keys.Qos.TELEMETRY, keys.Qos.CONTROL):
                key = keys.bench(f"telemetry-{qos.value}", qos)
                for m in messages[:1000]:  # warm-up: declare the publisher, let routing settle
                    bus.publish(key, m)
                time.sleep(0.5)
                bus.request(keys.bench("count"), request, BenchCount)  # reset the counter
                t0 = time.perf_counter()
                for m in messages:
                    bus.publish(key, m)
                send_s = time.perf_counter() - t0
                time.sleep(1.0)
                count = bus.request(keys.bench("count"), request, BenchCount)
                span = max(count.last_s - count.first_s, 1e-9)
                rate = count.received / max(span, send_s)
                rows.append((f"one-way validated msgs/s ({qos.value})", f"{rate:,.0f}", "target >= 20,000"))
                rows.append(
                    (
                        f"  delivered / sent ({qos.value})",
                        f"{count.received:,} / {n_messages:,}",
                        f"invalid {count.invalid}",
                    )
                )
    finally:
        if srv.stdin:
            srv.stdin.close()
        srv.wait(10)
        router.terminate()
        router.wait(10)
    print(
        f"bus benchmark — {platform.node()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{n_requests} requests, {n_messages} messages of {len(position(0).model_dump_json())} B JSON"
    )
    width = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"  {name.ljust(width)}  {value:>18}  {note}")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--role", choices=["client", "server"], default="client")
    parser.add_argument("--endpoint")
    parser.add_argument("--requests", type=int, default=5000)
    parser.add_argument("--messages", type=int, default=100_000)
    args = parser.parse_args()
    if args.role == "server":
        return server(args.endpoint)
    return client(args.requests, args.messages)


if __name__ == "__main__":
    raise SystemExit(main())
