"""The onboard measurement controller killed (SIGKILL) mid-flight and started again: its assignment is
taken back from its own journal, no capture is decided twice (the flight after the restart passes the
waypoints captured before it again), the captures decided before the kill but
not rendered are rendered, and every measurement reaches the flight recorder exactly once although the
recorder refuses the first deliveries (the outbox sends again until a receipt comes)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from run_helpers import stop_process, wait_for

from shared.bus import keys
from shared.bus.zenoh_bus import open_bus
from shared.config import BusSettings
from shared.errors import NoResponderError
from shared.messages.measurement import AssignmentAck, MeasurementDelivery, MeasurementReceipt

ROOT = Path(__file__).resolve().parents[3]


class Recorder:
    """A stand-in for the drone interface's flight recorder: keeps each delivery, refuses the first few."""

    def __init__(self, refuse_first: int) -> None:
        self.lock = threading.Lock()
        self.deliveries: list[MeasurementDelivery] = []
        self.refusals_left = refuse_first

    def __call__(self, delivery: MeasurementDelivery) -> MeasurementReceipt:
        with self.lock:
            if self.refusals_left > 0:
                self.refusals_left -= 1
                raise RuntimeError("recorder busy (refused on purpose)")
            duplicate = any(d.measurement.seq == delivery.measurement.seq for d in self.deliveries)
            self.deliveries.append(delivery)
        m = delivery.measurement
        return MeasurementReceipt(mission_id=m.mission_id, vehicle_id=m.vehicle_id, seq=m.seq, recorded=True,
                                  duplicate=duplicate)

    def seqs(self) -> set[int]:
        with self.lock:
            return {d.measurement.seq for d in self.deliveries}


def test_a_killed_controller_takes_its_assignment_back_and_loses_or_repeats_no_capture(
    mds_env, make_assignment, fly, tmp_path: Path
) -> None:
    endpoint = mds_env["MDS_BUS__ROUTER_ENDPOINTS"].strip('[]"')
    out = tmp_path / "meas"
    command = [sys.executable, "-m", "services.measurement", "--instance", "1", "--out", str(out)]
    router = subprocess.Popen([sys.executable, "-m", "shared.bus.router"], cwd=ROOT, env=mds_env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    logs = [tmp_path / "measurement1.log", tmp_path / "measurement2.log"]
    with open(logs[0], "wb") as log:
        first = subprocess.Popen(command, cwd=ROOT, env=mds_env, stdout=log, stderr=subprocess.STDOUT)
    second = None
    bus = None
    try:
        time.sleep(0.5)
        bus = open_bus(BusSettings(mode="client", router_endpoints=[endpoint], listen=[],
                                   request_timeout_s=2.0))
        recorder = Recorder(refuse_first=3)
        bus.serve(keys.measurement_record("1"), MeasurementDelivery, recorder)
        a = make_assignment()
        planned = a.measurement_plan.total_captures

        def assign() -> AssignmentAck | None:
            try:
                return bus.request(keys.measurement_assign("1"), a, AssignmentAck, timeout_s=2.0)
            except NoResponderError:
                return None

        wait_for(lambda: assign() is not None, 30, "the controller serving its assignment", lambda: None)
        flight = fly(a, np.random.default_rng(21))
        samples = list(zip(flight.positions, flight.attitudes, strict=True))
        half = len(samples) // 2
        for p, att in samples[:half]:
            bus.publish(keys.vehicle_telemetry("1", "attitude"), att)
            bus.publish(keys.vehicle_telemetry("1", "position"), p)
            time.sleep(0.004)
        journal = out / a.mission_id / "1" / "captures.jsonl"
        wait_for(lambda: journal.is_file() and len(journal.read_text().splitlines()) >= 3, 30,
                 "captures decided before the kill", lambda: None)
        first.send_signal(signal.SIGKILL)
        first.wait(10)
        decided_before = len(journal.read_text().splitlines())
        delivered_before = len(recorder.seqs())
        with open(logs[1], "wb") as log:  # started again, as the supervisor does; nobody assigns it again
            second = subprocess.Popen(command, cwd=ROOT, env=mds_env, stdout=log, stderr=subprocess.STDOUT)
        wait_for(lambda: decided_before <= len(recorder.seqs()), 60,
                 "the captures decided before the kill delivered after the restart",
                 lambda: f"{len(recorder.seqs())} of {decided_before}\n{logs[1].read_text()[-2000:]}")
        for p, att in samples:  # the flight goes on, past the waypoints already captured again
            bus.publish(keys.vehicle_telemetry("1", "attitude"), att)
            bus.publish(keys.vehicle_telemetry("1", "position"), p)
            time.sleep(0.004)
        wait_for(lambda: len(recorder.seqs()) >= planned, 60, "every planned capture delivered",
                 lambda: f"{len(recorder.seqs())} of {planned}\n{logs[1].read_text()[-2000:]}")
        time.sleep(1.0)  # nothing more comes
        with recorder.lock:
            deliveries = list(recorder.deliveries)
        print(f"{planned} planned, {decided_before} decided before the kill ({delivered_before} delivered "
              f"then), {len(deliveries)} deliveries after 3 refusals")
        by_seq = {}
        for d in deliveries:
            m = d.measurement
            by_seq.setdefault(m.seq, set()).add(
                (m.waypoint_index, m.sensor_id, m.process_id, m.capture_index))
        assert sorted(by_seq) == list(range(planned)), "every capture numbered once, none missing"
        assert all(len(slots) == 1 for slots in by_seq.values()), "a number always means the same capture"
        slots = [next(iter(v)) for v in by_seq.values()]
        assert len(set(slots)) == planned, "no capture decided twice across the restart"
        assert all(Path(d.measurement.file_path).is_file() for d in deliveries)
        assert deliveries[-1].pending == 0
        assert second.poll() is None
    finally:
        if bus is not None:
            bus.close()
        for proc in (first, second, router):
            if proc is not None:
                stop_process(proc)
