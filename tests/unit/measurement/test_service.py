"""The adapter on the in-memory bus: assignment ack, measurements announced and saved, warnings, coverage."""

from __future__ import annotations

import json
import queue
import time
from pathlib import Path

import numpy as np

from services.measurement.coverage import coverage_report
from services.measurement.service import MeasurementNode
from shared.bus import keys
from shared.bus.memory import InMemoryBus
from shared.messages.measurement import AssignmentAck, CoverageReport, Measurement, MeasurementWarning
from shared.messages.telemetry import VehiclePosition


def _collect(bus, key, model) -> queue.Queue:
    q: queue.Queue = queue.Queue()
    bus.subscribe(key, model, lambda _k, m: q.put(m))
    return q


def _drain(q: queue.Queue) -> list:
    out = []
    while not q.empty():
        out.append(q.get_nowait())
    return out


def test_flight_with_one_unreachable_waypoint_reports_exactly_its_points_missed(
    make_assignment, fly, tmp_path: Path
) -> None:
    a = make_assignment()
    far = a.measurement_plan.items[2].waypoint_index
    with InMemoryBus() as bus:
        got = _collect(bus, keys.vehicle_measurements("1"), Measurement)
        warnings = _collect(bus, keys.vehicle_measurement_warnings("1"), MeasurementWarning)
        node = MeasurementNode(
            bus, "1", tmp_path / "meas", carried_sensor_ids=["rgb", "ir"], width_px=160, height_px=120
        )
        try:
            bus.serve(keys.measurement_assign("1"), type(a), node.serve_assignment)
            ack = bus.request(keys.measurement_assign("1"), a, AssignmentAck, timeout_s=5.0)
            assert ack.ok and ack.loaded and ack.planned_captures == a.measurement_plan.total_captures
            bus.publish(keys.vehicle_measurement_plan("1"), a)  # the same assignment again: no reset
            flight = fly(a, np.random.default_rng(11), unreachable={far})
            for p, att in zip(flight.positions, flight.attitudes, strict=True):
                node.offer("attitude", att)
                node.offer("position", p)
            node.offer("position", flight.positions[10])  # time going backwards
            assert node.drain(30.0), "the controller did not catch up within 30 s"
        finally:
            node.close()
        time.sleep(0.2)
        measurements = _drain(got)
        notes = _drain(warnings)
    missed_here = sum(
        x.captures for i in a.measurement_plan.items if i.waypoint_index == far for x in i.actions
    )
    assert len(measurements) == a.measurement_plan.total_captures - missed_here
    assert len({(m.waypoint_index, m.sensor_id, m.process_id, m.capture_index) for m in measurements}) == len(
        measurements
    )
    assert [m.seq for m in sorted(measurements, key=lambda m: m.seq)] == list(range(len(measurements)))
    assert "time_backwards" in {w.code for w in notes}
    for m in measurements:
        image, sidecar = Path(m.file_path), Path(m.file_path).with_suffix(".json")
        assert image.is_file() and image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (
            Measurement.model_validate(
                {k: v for k, v in json.loads(sidecar.read_text()).items() if k in Measurement.model_fields}
            )
            == m
        )
        assert image.parent == tmp_path / "meas" / a.mission_id / "1"
        assert set(m.seen_point_ids) <= set(m.planned_point_ids)
    assert sum(len(m.seen_point_ids) for m in measurements) >= 0.8 * sum(
        len(m.planned_point_ids) for m in measurements
    )
    assert any(m.sensor_kind == "thermal" for m in measurements)

    report = coverage_report(
        a, measurements, positions=flight.positions, attitudes=flight.attitudes, out_dir=tmp_path / "cov"
    )
    missed = [p for p in report.points if not p.captured]
    far_points = {p.point_id for p in report.points if p.waypoint_index == far}
    assert far_points and {p.point_id for p in missed} == far_points
    assert {p.reason for p in missed} == {"waypoint_not_reached"}
    assert report.missed_by_reason == {"waypoint_not_reached": len(far_points)}
    assert CoverageReport.model_validate_json((tmp_path / "cov" / "coverage.json").read_text()) == report
    assert (tmp_path / "cov" / "coverage.png").stat().st_size > 1000


def test_assignment_for_a_sensor_not_carried_warns_and_never_crashes(make_assignment, tmp_path: Path) -> None:
    a = make_assignment()
    with InMemoryBus() as bus:
        warnings = _collect(bus, keys.vehicle_measurement_warnings("1"), MeasurementWarning)
        node = MeasurementNode(bus, "1", tmp_path, carried_sensor_ids=["rgb"], nav_timeout_s=0.3)
        try:
            ack = node.serve_assignment(a)
            assert not ack.ok and ack.loaded and ack.unsupported_sensor_ids == ("ir",)
            assert "'ir'" in ack.detail
            node.offer(
                "position",
                VehiclePosition(
                    vehicle_id="1",
                    seq=0,
                    time_s=1.0,
                    latitude_deg=40.453,
                    longitude_deg=-3.727,
                    altitude_amsl_m=655.0,
                    altitude_above_home_m=0.0,
                    velocity_ned_m_s=(0.0, 0.0, 0.0),
                ),
            )
            node.offer("camera", "not a capture")  # garbage reaches the worker: logged and warned, loop lives
            assert node.drain(10.0)
            time.sleep(0.8)  # navigation stops: the watchdog warns once
            node.offer(
                "position",
                VehiclePosition(
                    vehicle_id="1",
                    seq=1,
                    time_s=1.1,
                    latitude_deg=40.453,
                    longitude_deg=-3.727,
                    altitude_amsl_m=655.0,
                    altitude_above_home_m=0.0,
                    velocity_ned_m_s=(0.0, 0.0, 0.0),
                ),
            )
            assert node.drain(10.0)
            time.sleep(0.1)
        finally:
            node.close()
        codes = [w.code for w in _drain(warnings)]
    assert "unknown_sensor" in codes
    assert codes.count("navigation_lost") == 1 and codes.count("navigation_resumed") == 1
    assert "render_failed" in codes or "unplanned_capture" in codes


def test_autopilot_captures_missed_live_are_asked_for_and_taken_once(make_assignment, tmp_path: Path) -> None:
    """Captures published while nobody listened (this process down, the router down) come from the
    drone interface's list of the flight's captures: every planned one measured once, none twice."""
    from services.measurement.controller import MeasurementController
    from shared.messages.vehicle import CameraCapture, CapturesRequest, FlightCaptures

    a = make_assignment(trigger="autopilot")
    frame = MeasurementController(a).frame
    captures, index, t = [], 0, 100.0
    for item in a.measurement_plan.items:
        wp = np.array(a.flight_plan.waypoints[item.waypoint_index].position_enu_m)
        for _ in range(sum(x.captures for x in item.actions)):
            t += 0.5
            lat, lon, alt = frame.enu_to_geodetic(wp)
            captures.append(CameraCapture(vehicle_id="1", camera_component=100, image_index=index, time_s=t,
                                          latitude_deg=float(lat), longitude_deg=float(lon),
                                          altitude_amsl_m=float(alt), altitude_above_home_m=float(wp[2]),
                                          success=True))
            index += 1
    asked: list[CapturesRequest] = []

    def flight_captures(request: CapturesRequest) -> FlightCaptures:
        asked.append(request)
        return FlightCaptures(vehicle_id="1", mission_id=a.mission_id, captures=tuple(captures))

    with InMemoryBus() as bus:
        got = _collect(bus, keys.vehicle_measurements("1"), Measurement)
        warnings = _collect(bus, keys.vehicle_measurement_warnings("1"), MeasurementWarning)
        bus.serve(keys.vehicle_captures("1"), CapturesRequest, flight_captures)
        node = MeasurementNode(bus, "1", tmp_path / "meas", width_px=64, height_px=48)
        try:
            node.offer("assignment", a)
            for c in captures[:3] + captures[5:6]:  # heard live: the first three, then a jump past 3 and 4
                node.offer("camera", c)
            deadline = time.monotonic() + 30
            while node.measurements < len(captures) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert node.drain(10)
            time.sleep(0.3)
        finally:
            node.close()
        measurements = _drain(got)
        notes = _drain(warnings)
    assert asked, "the drone interface was never asked"
    assert len(measurements) == a.measurement_plan.total_captures == len(captures)
    assert sorted(m.image_index for m in measurements) == list(range(len(captures))), "each image once"
    assert node.replayed == len(captures) - 4
    assert not [w for w in notes if w.code in ("duplicate_capture", "unplanned_capture")], notes
