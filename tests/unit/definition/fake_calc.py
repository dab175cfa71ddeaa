"""A test double of the calculation service: a tiny but valid CalcReply for any mission (tests only)."""

from __future__ import annotations

import json
import threading

from shared.messages.calc import CalcReply, CalcRequest
from shared.messages.plan import FlightPlan, MeasurementPlan

__all__ = ["FakeCalculator", "tiny_reply"]


def tiny_reply(request: CalcRequest) -> CalcReply:
    spec = request.mission
    t = spec.takeoff
    wps = [
        {
            "index": 0,
            "role": "takeoff",
            "position_enu_m": [0, 0, 0],
            "height_above_takeoff_m": 0.0,
            "latitude_deg": t.latitude_deg,
            "longitude_deg": t.longitude_deg,
            "yaw_deg": 0,
            "tilt_deg": 0,
            "hover_s": 0,
        },
        {
            "index": 1,
            "role": "inspection",
            "position_enu_m": [30, 40, 15],
            "height_above_takeoff_m": 15.0,
            "latitude_deg": t.latitude_deg + 0.00036,
            "longitude_deg": t.longitude_deg + 0.00035,
            "yaw_deg": 90,
            "tilt_deg": -10,
            "hover_s": 2,
            "inspection_id": spec.inspections[0].id,
            "process_ids": ["photos"],
        },
        {
            "index": 2,
            "role": "landing",
            "position_enu_m": [0, 0, 0],
            "height_above_takeoff_m": 0.0,
            "latitude_deg": t.latitude_deg,
            "longitude_deg": t.longitude_deg,
            "yaw_deg": 0,
            "tilt_deg": 0,
            "hover_s": 0,
        },
    ]
    legs = [
        {
            "index": 0,
            "start": 0,
            "end": 1,
            "kind": "transit",
            "length_m": 52.2,
            "yaw_start_deg": 0,
            "yaw_end_deg": 90,
            "tilt_end_deg": -10,
        },
        {
            "index": 1,
            "start": 1,
            "end": 2,
            "kind": "landing",
            "length_m": 52.2,
            "yaw_start_deg": 90,
            "yaw_end_deg": 0,
            "tilt_end_deg": 0,
        },
    ]
    plan = FlightPlan.model_validate(
        {
            "mission_id": spec.id,
            "vehicle_id": spec.vehicle.id,
            "origin": {
                "latitude_deg": t.latitude_deg,
                "longitude_deg": t.longitude_deg,
                "altitude_amsl_m": t.altitude_amsl_m,
            },
            "waypoints": wps,
            "legs": legs,
            "total_length_m": 104.4,
            "total_hover_s": 2.0,
        }
    )
    measurement = MeasurementPlan.model_validate(
        {
            "mission_id": spec.id,
            "vehicle_id": spec.vehicle.id,
            "sensor_ids": [spec.vehicle.sensors[0].id],
            "items": [
                {
                    "waypoint_index": 1,
                    "hover_s": 2.0,
                    "actions": [
                        {
                            "sensor_id": spec.vehicle.sensors[0].id,
                            "process_id": "photos",
                            "inspection_id": spec.inspections[0].id,
                            "subfigure": "wall",
                            "duration_s": 2.0,
                            "period_s": 1.0,
                            "captures": 2,
                        }
                    ],
                }
            ],
            "total_captures": 2,
        }
    )
    wpl = "QGC WPL 110\n" + "".join(
        f"{w['index']}\t{1 if w['index'] == 0 else 0}\t3\t16\t{w['hover_s']}\t0\t0\t{w['yaw_deg']}\t"
        f"{w['latitude_deg']:.7f}\t{w['longitude_deg']:.7f}\t{w['height_above_takeoff_m']}\t1\n"
        for w in wps
    )
    return CalcReply(
        request_id=request.request_id,
        flight_plan=plan,
        measurement_plan=measurement,
        prediction={
            "duration_s": 61.5,
            "flights": 1,
            "samples_enu_m": [[0, 0, 0], [15, 20, 10], [30, 40, 15], [0, 0, 0]],
        },
        wpl_text=wpl,
        plan_json=json.dumps({"fileType": "Plan", "version": 1, "mission": {"items": []}}),
    )


class FakeCalculator:
    """Answers every request with :func:`tiny_reply`; counts calls; can be made to fail or to wait."""

    def __init__(self) -> None:
        self.calls: list[CalcRequest] = []
        self.fail: Exception | None = None
        self.gate: threading.Event | None = None

    def calculate(self, request: CalcRequest) -> CalcReply:
        self.calls.append(request)
        if self.gate is not None:
            self.gate.wait(10)
        if self.fail is not None:
            raise self.fail
        return tiny_reply(request)
