"""Benchmark of the simulated vehicle: largest real-time factor of one vehicle, vehicles per core at real
time.

Run: ``.venv/bin/python bench/sim.py [--seconds 20]``. Each vehicle streams PX4's default telemetry on
both SITL links over real UDP on 127.0.0.1 (to ports nobody listens on: the send cost is paid, no reader).
One process, one thread: the figures are per core.
"""

from __future__ import annotations

import argparse
import threading
import time

from services.sim_vehicle.mavlink_link import MavlinkLinks
from services.sim_vehicle.vehicle import SimVehicle, SimVehicleConfig, vehicle_loop


def _flying(v: SimVehicle) -> None:
    """Arm and take off so the benchmark measures a vehicle in flight (controllers active)."""
    for _ in range(60):
        v.step(time.monotonic())
    v.nav.set_mode(v.nav.mode.__class__.TAKEOFF)
    v.nav.arm()


def max_rtf(seconds: float, udp: bool) -> float:
    """Simulated seconds per wall second of one vehicle stepping as fast as it can."""
    cfg = SimVehicleConfig(instance=90, speed_factor=0.0, gcs_local_port=0, api_local_port=0, api_port=14999)
    v = SimVehicle(cfg)
    _flying(v)
    steps = int(seconds * cfg.physics_rate_hz)
    if not udp:
        t0 = time.perf_counter()
        for _ in range(steps):
            v.step(0.0)
        return seconds / (time.perf_counter() - t0)
    with MavlinkLinks.open(cfg, v.system_id) as links:
        stop = threading.Event()
        t0 = time.perf_counter()
        target = v.clock.now_s + seconds

        def until(state: object) -> None:
            if v.clock.now_s >= target:
                stop.set()

        vehicle_loop(v, links, stop, until)
        return (v.clock.now_s - (target - seconds)) / (time.perf_counter() - t0)


def fleet_at_real_time(count: int, seconds: float) -> float:
    """Worst real-time factor of *count* vehicles stepped round-robin by one thread, paced at 1x."""
    vehicles = []
    opened = []
    for i in range(count):
        cfg = SimVehicleConfig(instance=100 + i, gcs_local_port=0, api_local_port=0, api_port=15000 + i)
        v = SimVehicle(cfg)
        _flying(v)
        cm = MavlinkLinks.open(cfg, v.system_id)
        links = cm.__enter__()
        vehicles.append((v, links))
        opened.append(cm)
    try:
        dt = vehicles[0][0].clock.step_s
        t0 = time.perf_counter()
        sim = 0.0
        while sim < seconds:
            sim += dt
            for v, links in vehicles:
                for link, msg in links.receive(0.0):
                    v.handle(link, msg, time.monotonic())
                for out in v.step(time.monotonic()):
                    links.send(out.link, out.component_id, out.message)
            lag = t0 + sim - time.perf_counter()
            if lag > 0:
                time.sleep(lag)
        return sim / (time.perf_counter() - t0)
    finally:
        for cm in opened:
            cm.__exit__(None, None, None)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per measurement")
    args = parser.parse_args(argv)
    core = max_rtf(args.seconds, udp=False)
    full = max_rtf(args.seconds, udp=True)
    print("| measurement | value |")
    print("| --- | --- |")
    print(f"| max real-time factor, core only (no sockets), 50 Hz physics | {core:.1f}x |")
    print(f"| max real-time factor, with UDP telemetry on both links | {full:.1f}x |")
    estimate = max(1, int(full))
    n = estimate
    while True:
        rtf = fleet_at_real_time(n, min(args.seconds, 10.0))
        if rtf >= 0.98 or n == 1:
            break
        n = max(1, int(n * 0.8))
    print(
        f"| vehicles one core keeps at real time (verified {min(args.seconds, 10.0):g} s) | "
        f"{n} (rtf {rtf:.2f}) |"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
