"""Start flight goes through the drone interface: FLYING only once the vehicle has the verified mission.

The calculation is the real one (served on an in-memory bus); the drone interface is a recording
stand-in on the same bus (its real form is exercised end to end in tests/e2e).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from services.calculation.outputs import load_mission
from services.calculation.service import handle_request
from services.definition.access import Actor, create_actor
from services.definition.calculator import BusCalculator
from services.definition.errors import UnavailableError
from services.definition.launcher import BusFlightLauncher
from services.definition.lifecycle import MissionState
from services.definition.notifier import BusNotifier
from services.definition.repository import SqliteRepository
from services.definition.usecases import Missions
from services.notifications.service import Notifications
from services.notifications.store import NotificationStore
from shared.bus import keys
from shared.bus.memory import InMemoryBus
from shared.messages import CalcRequest, VehicleCommand, VehicleCommandReply, VehicleStatus

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


class StandInDroneInterface:
    def __init__(self, refuse_upload: str | None = None) -> None:
        self.commands: list[VehicleCommand] = []
        self.refuse_upload = refuse_upload

    def __call__(self, command: VehicleCommand) -> VehicleCommandReply:
        self.commands.append(command)
        status = VehicleStatus(vehicle_id="1", seq=0, ground_unix_ns=0, phase="ready", connected=True)
        if command.kind == "upload" and self.refuse_upload:
            return VehicleCommandReply(ok=False, detail=self.refuse_upload, status=status)
        return VehicleCommandReply(ok=True, detail=f"{command.kind} done", status=status, upload_s=0.1)


@pytest.fixture
def setup(tmp_path: Path) -> Iterator[tuple[Missions, InMemoryBus, Actor, Actor]]:
    bus = InMemoryBus(request_timeout_s=30)
    repo = SqliteRepository(tmp_path / "m.sqlite3")
    store = NotificationStore(tmp_path / "n.sqlite3")
    handles = [*Notifications(bus, store).declare(), bus.serve(keys.calc_run(), CalcRequest, handle_request)]
    create_actor(repo, "alice", "user", "Alice")
    create_actor(repo, "p1", "pilot", "Pilot One")
    missions = Missions(repo, BusCalculator(bus, timeout_s=60), BusNotifier(bus, timeout_s=5),
                        launcher=BusFlightLauncher(bus, upload_timeout_s=5, start_timeout_s=5))
    try:
        yield missions, bus, Actor("alice", "user", "Alice"), Actor("p1", "pilot", "Pilot One")
    finally:
        for h in handles:
            h.close()
        bus.close()
        store.close()
        repo.close()


def accepted(missions: Missions, user: Actor, pilot: Actor) -> str:
    spec = load_mission(EXAMPLES / "hv_tower.yaml")
    spec = spec.model_copy(update={"vehicle": spec.vehicle.model_copy(update={"id": "1"})})
    record = missions.create(user, spec)
    missions.generate(user, record.id)
    missions.approve(user, record.id, "p1")
    missions.accept(pilot, record.id)
    return record.id


def test_start_uploads_then_starts_then_marks_flying(setup) -> None:
    missions, bus, user, pilot = setup
    mission_id = accepted(missions, user, pilot)
    drone = StandInDroneInterface()
    bus.serve(keys.vehicle_cmd("1"), VehicleCommand, drone)
    record = missions.start_flight(pilot, mission_id)
    assert record.state is MissionState.FLYING
    assert [c.kind for c in drone.commands] == ["upload", "start"]
    upload = drone.commands[0]
    assert upload.mission is not None and upload.mission.mission_id == mission_id
    assert upload.assignment is not None and upload.assignment.flight_plan.mission_id == mission_id
    assert upload.requested_by == "p1"
    assert "armed and started" in missions.repo.audit(mission_id)[-1].detail


def test_a_refused_upload_leaves_the_mission_accepted(setup) -> None:
    missions, bus, user, pilot = setup
    mission_id = accepted(missions, user, pilot)
    drone = StandInDroneInterface(refuse_upload="upload refused by the vehicle: NO_SPACE at item 0")
    bus.serve(keys.vehicle_cmd("1"), VehicleCommand, drone)
    with pytest.raises(UnavailableError, match="NO_SPACE"):
        missions.start_flight(pilot, mission_id)
    assert missions.get(pilot, mission_id).state is MissionState.ACCEPTED
    assert [c.kind for c in drone.commands] == ["upload"], "never started after a failed upload"


def test_no_drone_interface_is_a_clear_error(setup) -> None:
    missions, _bus, user, pilot = setup
    mission_id = accepted(missions, user, pilot)
    with pytest.raises(UnavailableError, match="no service answers on mds/vehicles/1/cmd"):
        missions.start_flight(pilot, mission_id)
    assert missions.get(pilot, mission_id).state is MissionState.ACCEPTED
