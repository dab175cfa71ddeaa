"""One mission flown on one MAVLink vehicle and recorded, without the bus: upload, verify, arm, start,
follow to the landing, record as the drone interface records (the benchmark and the PX4 tests fly this).

Everything is timed on the vehicle's clock where it matters (the recording's positions carry the
vehicle's ``time_boot_ms``); the wall-clock bound only stops a flight that never ends.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

from services.drone_interface.controller import VehicleController
from services.drone_interface.link import LinkError, VehicleLink
from services.drone_interface.recording import FlightRecorder
from shared.bus import keys
from shared.messages.base import MdsMessage
from shared.messages.mavlink import MavMission
from shared.messages.telemetry import VehiclePosition

__all__ = ["FlightResult", "fly_recorded"]


@dataclass(frozen=True)
class FlightResult:
    """How a flight ended: ``landed`` (the mission finished on the ground), the wall seconds it took,
    the last phase seen and, if it failed, why."""

    landed: bool
    wall_s: float
    phase: str
    error: str | None = None


def fly_recorded(link_url: str, mission: MavMission, recording: Path, *, vehicle_id: str = "1",
                 connect_timeout_s: float = 30.0, ready_timeout_s: float = 60.0,
                 flight_timeout_s: float = 3600.0) -> FlightResult:
    """Fly ``mission`` on the vehicle at ``link_url`` and record it to ``recording`` (MCAP).

    Parameters
    ----------
    link_url
        pymavlink URL of the vehicle's link (``udpin:127.0.0.1:14540`` for PX4 SITL instance 0).
    mission
        The translated mission (``CalcProducts.missions[k]``).
    recording
        Where the MCAP file goes (finished on every exit path).
    connect_timeout_s, ready_timeout_s, flight_timeout_s
        Wall-clock bounds: first heartbeat, readiness to arm (home, GPS, mission valid), landing.
    """
    recording.parent.mkdir(parents=True, exist_ok=True)
    recorder = FlightRecorder(recording, metadata={"mission_id": mission.mission_id, "vehicle_id": vehicle_id,
                                                   "flight_index": str(mission.flight_index)})
    lock = threading.Lock()

    def publish(kind: str, message: MdsMessage) -> None:
        key = keys.vehicle_state(vehicle_id) if kind == "status" else keys.vehicle_telemetry(vehicle_id, kind)
        now = time.time_ns()
        with lock:
            recorder.write_message(key.expr, message, now)
            if isinstance(message, VehiclePosition):
                recorder.write_location(message, now)

    started = time.monotonic()
    link = VehicleLink(link_url)
    controller = VehicleController(vehicle_id, link, publish, ready_timeout_s=ready_timeout_s)
    error: str | None = None
    try:
        deadline = time.monotonic() + connect_timeout_s
        while controller.phase != "idle" and time.monotonic() < deadline:
            time.sleep(0.05)
        if controller.phase != "idle":
            raise LinkError(f"no heartbeat from {link_url} within {connect_timeout_s:g} s")
        controller.upload(mission)
        controller.start(mission.mission_id)
        deadline = time.monotonic() + flight_timeout_s
        while controller.phase != "landed" and time.monotonic() < deadline:
            time.sleep(0.2)
        if controller.phase != "landed":
            error = f"did not land within {flight_timeout_s:g} s (phase {controller.phase})"
        time.sleep(1.0)  # the last telemetry after touch-down
    except LinkError as exc:
        error = str(exc)
    finally:
        phase = controller.phase
        controller.close()
        link.close()
        with lock:
            recorder.close()
    return FlightResult(landed=error is None, wall_s=time.monotonic() - started, phase=phase, error=error)
