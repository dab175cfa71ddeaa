"""The measurement service as its own process behind a real zenoh router: assignment acked over the
queryable, published telemetry triggers every planned capture once, measurements and files appear."""

from __future__ import annotations

import contextlib
import queue
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from run_helpers import stop_process

from shared.bus import keys
from shared.bus.zenoh_bus import open_bus
from shared.config import BusSettings
from shared.errors import NoResponderError
from shared.messages.measurement import AssignmentAck, Measurement, MeasurementWarning

ROOT = Path(__file__).resolve().parents[3]


def test_measurement_process_captures_each_planned_shot_once(
    mds_env, make_assignment, fly, tmp_path: Path
) -> None:
    endpoint = mds_env["MDS_BUS__ROUTER_ENDPOINTS"].strip('[]"')
    router = subprocess.Popen(
        [sys.executable, "-m", "shared.bus.router"],
        cwd=ROOT,
        env=mds_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    out = tmp_path / "meas"
    service = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.measurement",
            "--instance",
            "1",
            "--out",
            str(out),
            "--width",
            "160",
            "--height",
            "120",
        ],
        cwd=ROOT,
        env=mds_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    bus = None
    try:
        time.sleep(0.5)
        bus = open_bus(
            BusSettings(mode="client", router_endpoints=[endpoint], listen=[], request_timeout_s=2.0)
        )
        got: queue.Queue[Measurement] = queue.Queue()
        warnings: queue.Queue[MeasurementWarning] = queue.Queue()
        bus.subscribe(keys.vehicle_measurements("1"), Measurement, lambda _k, m: got.put(m))
        bus.subscribe(
            keys.vehicle_measurement_warnings("1"), MeasurementWarning, lambda _k, m: warnings.put(m)
        )
        a = make_assignment()
        deadline, last = time.monotonic() + 30.0, "nothing"
        ack = None
        while ack is None and time.monotonic() < deadline:
            try:
                ack = bus.request(keys.measurement_assign("1"), a, AssignmentAck, timeout_s=2.0)
            except NoResponderError as exc:
                last = str(exc)
                time.sleep(0.2)
        assert ack is not None, (
            f"measurement did not serve {keys.measurement_assign('1')} within 30 s ({last})"
        )
        assert ack.ok and ack.planned_captures == a.measurement_plan.total_captures
        flight = fly(a, np.random.default_rng(21))
        for p, att in zip(flight.positions, flight.attitudes, strict=True):
            bus.publish(keys.vehicle_telemetry("1", "attitude"), att)
            bus.publish(keys.vehicle_telemetry("1", "position"), p)
            time.sleep(0.004)  # paced like a vehicle at 25x speed (10 Hz of vehicle time): telemetry may drop
        received: list[Measurement] = []
        deadline = time.monotonic() + 40.0
        while len(received) < a.measurement_plan.total_captures and time.monotonic() < deadline:
            with contextlib.suppress(queue.Empty):
                received.append(got.get(timeout=0.5))
        assert len(received) == a.measurement_plan.total_captures, (
            f"{len(received)} of {a.measurement_plan.total_captures} measurements within 40 s"
        )
        time.sleep(0.5)
        assert got.empty(), "a capture was announced twice"
        keys_seen = {(m.waypoint_index, m.sensor_id, m.process_id, m.capture_index) for m in received}
        assert len(keys_seen) == len(received)
        assert all(Path(m.file_path).is_file() and Path(m.file_path).is_relative_to(out) for m in received)
        assert service.poll() is None
    finally:
        if bus is not None:
            bus.close()
        stop_process(service)
        stop_process(router)
    assert service.returncode == 0, service.stderr.read().decode()[-2000:] if service.stderr else ""
