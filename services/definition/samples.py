"""A small valid mission to start from: one vertical tower (cylinder) inspected by one camera."""

from __future__ import annotations

from shared.messages.mission import MissionSpec

__all__ = ["template_mission"]

_TEMPLATE = {
    "id": "tower-inspection",
    "description": "Inspection of a telecom tower",
    "takeoff": {"latitude_deg": 40.4530, "longitude_deg": -3.7260, "altitude_amsl_m": 650.0},
    "landing": {"latitude_deg": 40.4530, "longitude_deg": -3.7260, "height_above_takeoff_m": 0.0},
    "vehicle": {
        "id": "sim-1",
        "model": "PX4-like quadrotor",
        "sensors": [{"id": "cam", "kind": "optical", "horizontal_fov_deg": 70.0, "vertical_fov_deg": 55.0}],
    },
    "inspections": [
        {
            "id": "tower",
            "description": "tower body",
            "shape": {
                "kind": "cylinder",
                "bottom_center": {
                    "latitude_deg": 40.45345,
                    "longitude_deg": -3.72560,
                    "height_above_takeoff_m": 0.0,
                },
                "top_center": {
                    "latitude_deg": 40.45345,
                    "longitude_deg": -3.72560,
                    "height_above_takeoff_m": 30.0,
                },
                "radius_m": 2.0,
            },
            "standoff": {"min_m": 8.0, "max_m": 12.0},
            "strategy": {"kind": "normal"},
            "processes": [
                {
                    "id": "photos",
                    "sensor_id": "cam",
                    "measurement_duration_s": 2.0,
                    "measurement_period_s": 1.0,
                    "linear_sampling_distance_m": 10.0,
                    "angular_sampling_distance_deg": 90.0,
                }
            ],
        }
    ],
}


def template_mission() -> MissionSpec:
    return MissionSpec.model_validate(_TEMPLATE)
