"""Coverage from a recording: the assignment, the measurements and the flown track are read back from MCAP."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.drone_interface.recording import FlightRecorder
from services.measurement.controller import MeasurementController
from services.measurement.from_recording import coverage_from_recording
from services.measurement.sensors import SensorSuite
from shared.errors import InputError


def test_coverage_of_a_recorded_flight_with_one_unreachable_waypoint(make_assignment, fly,
                                                                     tmp_path: Path) -> None:
    assignment = make_assignment(trigger="controller")
    inspection = [w.index for w in assignment.flight_plan.waypoints if w.role == "inspection"]
    unreachable = inspection[1]
    flight = fly(assignment, np.random.default_rng(3), unreachable=[unreachable])
    controller = MeasurementController(assignment)
    rig = SensorSuite(assignment.mission, "1", tmp_path / "images", width_px=32, height_px=24)
    measurements = []
    for position, attitude in zip(flight.positions, flight.attitudes, strict=True):
        controller.on_attitude(attitude)
        for order in controller.on_position(position).orders:
            measurements.append(rig.capture(order, assignment.mission_id, len(measurements)))
    path = tmp_path / "flight.mcap"
    with FlightRecorder(path) as recorder:
        recorder.write_message("mds/vehicles/1/measurement_plan", assignment, 1)
        for k, (position, attitude) in enumerate(zip(flight.positions, flight.attitudes, strict=True)):
            recorder.write_message("mds/vehicles/1/telemetry/position", position, 10 + k)
            recorder.write_message("mds/vehicles/1/telemetry/attitude", attitude, 10 + k)
        for k, measurement in enumerate(measurements):
            recorder.write_message("mds/vehicles/1/measurements", measurement, 10**6 + k)
    report = coverage_from_recording(path, tmp_path / "coverage")
    missed = [p for p in report.points if not p.captured]
    assert missed and {p.waypoint_index for p in missed} == {unreachable}
    assert all(p.reason == "waypoint_not_reached" for p in missed)
    assert ((tmp_path / "coverage" / "coverage.json").is_file()
            and (tmp_path / "coverage" / "coverage.png").is_file())


def test_a_recording_without_assignment_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    with FlightRecorder(path):
        pass
    with pytest.raises(InputError, match="no measurement assignment recorded"):
        coverage_from_recording(path)
