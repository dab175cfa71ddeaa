"""Benchmark: upload and verify a 1,000-item mission over loopback UDP, with 0 % and 10 % packet loss.

Usage: python bench/upload.py [--items 1000] [--runs 5]

A simulated vehicle (services.sim_vehicle, its own thread) speaks MAVLink 2 on 127.0.0.1; the drone
interface's link and mission transfer (the code `mds` uses) upload the items, read them back and
compare them. Between the two sits a UDP relay that drops each datagram, in either direction, with
the given probability (seeded). Prints medians over the runs; never fails on a figure.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.drone_interface.link import VehicleLink
from services.drone_interface.transfer import TransferError, upload_verified
from services.sim_vehicle.vehicle import SimVehicleConfig, run_vehicle
from shared.messages.mavlink import MavItem
from shared.netem import LossyRelay, free_udp_port


def mission(n: int, lat: float, lon: float) -> list[MavItem]:
    items = [MavItem(seq=0, frame=3, command=22, z=10.0, x=lat, y=lon)]
    for k in range(1, n - 1):
        items.append(MavItem(seq=k, frame=3, command=16, param2=0.3, param4=float(k % 360),
                             x=lat + 1e-5 * (k % 50), y=lon + 1e-5 * (k // 50), z=10.0 + k % 7))
    items.append(MavItem(seq=n - 1, frame=3, command=21, param4=None, x=lat, y=lon))
    return items


def measure(items: list[MavItem], loss: float, runs: int, instance: int) -> tuple[list[float], int, int]:
    relay_port, ground_port = free_udp_port(), free_udp_port()
    config = SimVehicleConfig(instance=instance, gcs_port=None, api_port=relay_port, speed_factor=1.0)
    stop = threading.Event()
    vehicle = threading.Thread(target=run_vehicle, args=(config, stop), daemon=True)
    vehicle.start()
    relay = LossyRelay(relay_port, ground_port, loss, seed=7)
    times: list[float] = []
    failures = 0
    try:
        with VehicleLink(f"udpin:127.0.0.1:{ground_port}") as link:
            link.wait_heartbeat(20)
            for _ in range(runs):
                try:
                    times.append(upload_verified(link, items, attempts=3))
                except TransferError as exc:
                    failures += 1
                    print(f"  upload failed at {loss:.0%} loss: {exc}", file=sys.stderr)
        return times, failures, relay.dropped
    finally:
        relay.close()
        stop.set()
        vehicle.join(5)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--items", type=int, default=1000)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    items = mission(args.items, 47.397742, 8.545594)
    print(f"upload benchmark — {platform.node()}, Python {platform.python_version()}, {args.items} items, "
          f"{args.runs} runs each (upload + download + item-by-item compare)")
    for n, loss in enumerate((0.0, 0.10)):
        times, failures, dropped = measure(items, loss, args.runs, instance=60 + n)
        median = statistics.median(times) if times else float("nan")
        print(f"  loss {loss:4.0%}: median {median:6.2f} s, min {min(times, default=float('nan')):6.2f} s, "
              f"max {max(times, default=float('nan')):6.2f} s, failed {failures}/{args.runs}, "
              f"datagrams dropped {dropped}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
