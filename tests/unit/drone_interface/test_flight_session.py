"""The flight recorder's measurement deliveries: each measurement recorded once whatever the resends,
refused (not recorded, and said why) for another mission or with no recording open, in the file before
the receipt says so, and a flight taken back after a restart keeping the numbers its first segment holds."""

from __future__ import annotations

from pathlib import Path

from run_helpers import photo_mission

from services.drone_interface.journal import FlightJournal
from services.drone_interface.recording import read_messages
from services.drone_interface.service import FlightSession
from shared.bus.memory import InMemoryBus
from shared.messages.measurement import Measurement, MeasurementDelivery


class Link:
    """What the session needs of a vehicle link: a name and a tap for raw frames (none here)."""

    url = "udpin:127.0.0.1:1"

    def add_tap(self, tap) -> None:
        pass

    def remove_tap(self, tap) -> None:
        pass


def delivery(seq: int, mission: str = "m-1", pending: int = 0) -> MeasurementDelivery:
    m = Measurement(mission_id=mission, vehicle_id="7", seq=seq, sensor_id="rgb", sensor_kind="optical",
                    process_id="p", trigger="controller", waypoint_index=seq, capture_index=0,
                    time_s=1.0 + seq, latitude_deg=40.0, longitude_deg=-3.0, altitude_amsl_m=700.0,
                    altitude_above_home_m=10.0,
                    position_enu_m=(0.0, 0.0, 10.0), yaw_deg=0.0, tilt_deg=0.0, width_px=64, height_px=48,
                    file_path=f"/m/{seq}.png")
    return MeasurementDelivery(measurement=m, pending=pending)


def recorded_seqs(path: Path) -> list[int]:
    return [Measurement.model_validate_json(m.data).seq for m in read_messages(path)
            if m.topic == "/bus/mds/vehicles/7/measurements"]


def test_each_measurement_is_recorded_once_and_foreign_ones_are_refused(tmp_path: Path) -> None:
    with InMemoryBus() as bus:
        session = FlightSession(bus, Link(), "7", tmp_path)
        refused = session.record_measurement(delivery(0))
        assert not refused.recorded and "no recording of mission m-1 is open" in refused.detail
        path = session.start("m-1", 0)
        receipts = [session.record_measurement(delivery(seq, pending=3 - seq)) for seq in (0, 1, 1, 0, 2)]
        assert [(r.seq, r.recorded, r.duplicate) for r in receipts] == [
            (0, True, False), (1, True, False), (1, True, True), (0, True, True), (2, True, False)]
        assert session.measurements_pending == 1
        assert recorded_seqs(path) == [0, 1, 2], "in the file (as a kill would leave it) once acknowledged"
        other = session.record_measurement(delivery(3, mission="m-2"))
        assert not other.recorded and "mission m-1's" in other.detail
        session.stop()
        assert recorded_seqs(path) == [0, 1, 2]

        journal = FlightJournal(vehicle_id="7", mission_id="m-1", phase="flying",
                                mission=photo_mission("m-1", 50.0), recording_first=str(path),
                                recording_segments=1)
        resumed = FlightSession(bus, Link(), "7", tmp_path)
        second = resumed.resume(journal, measured={0, 1, 2})
        assert second is not None and second.name == path.stem + ".seg2.mcap"
        again = [resumed.record_measurement(delivery(seq)) for seq in (2, 3)]
        assert [(r.recorded, r.duplicate) for r in again] == [(True, True), (True, False)]
        resumed.stop()
        assert recorded_seqs(path) == [0, 1, 2, 3], "the whole flight, each measurement once"
