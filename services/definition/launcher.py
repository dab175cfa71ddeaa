"""How the definition service puts an accepted mission in the air: the :class:`FlightLauncher` protocol.

The pilot's "start flight" is the explicit start the drone interface waits for: :class:`BusFlightLauncher`
asks it (``mds/vehicles/<vehicle>/cmd``) to upload the mission — read back and compared item by item —
then to arm and start it. Only when both succeed does the mission become FLYING; otherwise the
pilot gets the drone interface's reason and the mission stays ACCEPTED: a failed upload leaves no
verified mission aboard (the drone interface starts nothing unverified), a failed start leaves the
vehicle disarmed with the verified mission, and a later start flight uploads again.
"""

from __future__ import annotations

from typing import Protocol

from services.definition.errors import UnavailableError
from shared.bus import keys
from shared.bus.api import Bus
from shared.errors import BusError
from shared.messages.calc import CalcReply
from shared.messages.mission import MissionSpec
from shared.messages.vehicle import MeasurementAssignment, VehicleCommand, VehicleCommandReply

__all__ = ["BusFlightLauncher", "FlightLauncher"]


class FlightLauncher(Protocol):
    def launch(self, spec: MissionSpec, reply: CalcReply, *, requested_by: str, flight_index: int = 0) -> str:
        """Upload and start one flight of a calculated mission; return what happened, or raise
        :class:`UnavailableError` saying why not."""
        ...


class BusFlightLauncher:
    """Asks the drone interface over the bus."""

    def __init__(self, bus: Bus, *, upload_timeout_s: float = 60.0, start_timeout_s: float = 30.0) -> None:
        # a start waits up to 10 s for the vehicle to be ready to arm, then arms and starts (retried
        # commands): the reply must come before this deadline, or a vehicle could fly a mission whose
        # state still says ACCEPTED
        self._bus = bus
        self._upload_timeout_s = upload_timeout_s
        self._start_timeout_s = start_timeout_s

    def _ask(self, vehicle_id: str, command: VehicleCommand, timeout_s: float) -> VehicleCommandReply:
        try:
            reply = self._bus.request(keys.vehicle_cmd(vehicle_id), command, VehicleCommandReply,
                                      timeout_s=timeout_s)
        except BusError as exc:
            raise UnavailableError(f"vehicle {vehicle_id}: {command.kind} failed: {exc}") from exc
        if not reply.ok:
            detail = reply.detail  # the drone interface's errors name the vehicle already
            named = (detail if detail.startswith(f"vehicle {vehicle_id}")
                     else f"vehicle {vehicle_id}: {detail}")
            raise UnavailableError(f"{command.kind} failed: {named}")
        return reply

    def launch(self, spec: MissionSpec, reply: CalcReply, *, requested_by: str, flight_index: int = 0) -> str:
        if not reply.missions:
            raise UnavailableError(
                f"mission {spec.id}: the calculation holds no MAVLink upload (generate it again)")
        if not 0 <= flight_index < len(reply.missions):
            raise UnavailableError(f"mission {spec.id}: flight {flight_index + 1} of {len(reply.missions)} "
                                   "does not exist")
        mission = reply.missions[flight_index]
        vehicle_id = spec.vehicle.id
        assignment = MeasurementAssignment(
            mission_id=spec.id, vehicle_id=vehicle_id, mission=spec, flight_plan=reply.flight_plan,
            measurement_plan=reply.measurement_plan,
            trigger="autopilot" if spec.vehicle.measurement_trigger == "autopilot" else "controller",
        )
        uploaded = self._ask(vehicle_id, VehicleCommand(kind="upload", mission_id=spec.id, mission=mission,
                                                        assignment=assignment, requested_by=requested_by),
                             self._upload_timeout_s)
        self._ask(vehicle_id, VehicleCommand(kind="start", mission_id=spec.id, requested_by=requested_by),
                  self._start_timeout_s)
        return (f"flight {flight_index + 1}/{len(reply.missions)} on vehicle {vehicle_id}: "
                f"{uploaded.detail}; armed and started")
