"""Fixtures of the measurement tests: a small mission, its plans, an assignment and a simulated flight."""

from __future__ import annotations

from collections.abc import Callable, Collection
from dataclasses import dataclass

import numpy as np
import pytest

from services.calculation.planner import PlanResult, mission_frame, plan_mission
from shared.geodesy import enu_to_ned, wrap_deg_180, wrap_deg_360
from shared.messages.mission import MissionSpec
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import MeasurementAssignment, VehicleAttitude

LAT, LON, ALT = 40.453, -3.727, 655.0


def _offset(north_m: float, east_m: float) -> tuple[float, float]:
    return LAT + north_m / 111_000.0, LON + east_m / (111_000.0 * np.cos(np.radians(LAT)))


@pytest.fixture(scope="session")
def small_mission() -> MissionSpec:
    """A vertical cylinder 20 m north: rgb (2 captures) and ir (1 capture) on its wall."""
    lat, lon = _offset(20.0, 0.0)
    return MissionSpec.model_validate(
        {
            "id": "m-small",
            "takeoff": {"latitude_deg": LAT, "longitude_deg": LON, "altitude_amsl_m": ALT},
            "landing": {"latitude_deg": LAT, "longitude_deg": LON},
            "vehicle": {
                "id": "v1",
                "sensors": [
                    {"id": "rgb", "kind": "optical", "horizontal_fov_deg": 70.0},
                    {"id": "ir", "kind": "thermal", "horizontal_fov_deg": 45.0},
                ],
            },
            "inspections": [
                {
                    "id": "pole",
                    "shape": {
                        "kind": "cylinder",
                        "radius_m": 1.5,
                        "bottom_center": {
                            "latitude_deg": lat,
                            "longitude_deg": lon,
                            "height_above_takeoff_m": 0.0,
                        },
                        "top_center": {
                            "latitude_deg": lat,
                            "longitude_deg": lon,
                            "height_above_takeoff_m": 8.0,
                        },
                    },
                    "standoff": {"min_m": 4.0, "max_m": 6.0},
                    "processes": [
                        {
                            "id": "pole-rgb",
                            "sensor_id": "rgb",
                            "measurement_duration_s": 1.0,
                            "measurement_period_s": 0.5,
                            "linear_sampling_distance_m": 4.0,
                            "angular_sampling_distance_deg": 90.0,
                            "subfigures": ["wall"],
                        },
                        {
                            "id": "pole-ir",
                            "sensor_id": "ir",
                            "measurement_duration_s": 0.0,
                            "measurement_period_s": 1.0,
                            "linear_sampling_distance_m": 8.0,
                            "angular_sampling_distance_deg": 180.0,
                            "subfigures": ["wall"],
                        },
                    ],
                }
            ],
        }
    )


@pytest.fixture(scope="session")
def small_plan(small_mission: MissionSpec) -> PlanResult:
    return plan_mission(small_mission)


@pytest.fixture
def make_assignment(
    small_mission: MissionSpec, small_plan: PlanResult
) -> Callable[..., MeasurementAssignment]:
    def make(**fields: object) -> MeasurementAssignment:
        base: dict[str, object] = {
            "mission_id": small_mission.id,
            "vehicle_id": "1",
            "mission": small_mission,
            "flight_plan": small_plan.flight_plan,
            "measurement_plan": small_plan.measurement_plan,
            "acceptance_radius_m": 1.0,
            "yaw_tolerance_deg": 10.0,
            "steady_speed_m_s": 0.3,
        }
        return MeasurementAssignment(**(base | fields))  # type: ignore[arg-type]

    return make


@dataclass
class Flight:
    """A simulated flight: true ENU positions ``(N, 3)``, times, yaw, and the telemetry it produced."""

    t_s: np.ndarray
    truth_enu_m: np.ndarray
    gps_enu_m: np.ndarray
    yaw_deg: np.ndarray
    positions: list[VehiclePosition]
    attitudes: list[VehicleAttitude]


def simulate_flight(
    assignment: MeasurementAssignment,
    rng: np.random.Generator,
    *,
    gps_std_m: float = 0.3,
    vel_std_m_s: float = 0.05,
    yaw_std_deg: float = 0.5,
    speed_m_s: float = 3.0,
    rate_hz: float = 10.0,
    unreachable: Collection[int] = (),
    yaw_offset_deg: dict[int, float] | None = None,
    extra_hold_s: float = 2.0,
) -> Flight:
    """Fly the flight plan's waypoints in order at constant speed, holding at measured ones.

    An ``unreachable`` waypoint is approached but the vehicle holds 5 m short of it (east);
    ``yaw_offset_deg`` turns the vehicle off the planned yaw at the given waypoints.
    """
    plan = assignment.flight_plan
    holds = {i.waypoint_index: i.hover_s for i in assignment.measurement_plan.items}
    dt = 1.0 / rate_hz
    ts, ps, vs, ys = [], [], [], []
    t = 0.0
    pos = np.array(plan.waypoints[0].position_enu_m, dtype=float)
    yaw = plan.waypoints[0].yaw_deg
    for w in plan.waypoints[1:]:
        goal = np.array(w.position_enu_m, dtype=float)
        if w.index in unreachable:
            goal = goal + np.array([5.0, 0.0, 0.0])
        goal_yaw = w.yaw_deg + (yaw_offset_deg or {}).get(w.index, 0.0)
        length = float(np.linalg.norm(goal - pos))
        n = max(1, int(np.ceil(length / speed_m_s / dt)))
        vel = (goal - pos) / (n * dt)
        turn = float(wrap_deg_180(goal_yaw - yaw))
        for k in range(1, n + 1):
            t += dt
            ts.append(t)
            ps.append(pos + vel * k * dt)
            vs.append(vel)
            ys.append(yaw + turn * k / n)
        pos, yaw = goal, goal_yaw
        hold = holds.get(w.index, 0.0) + extra_hold_s if w.index in holds else 0.0
        for _ in range(int(np.ceil(hold / dt))):
            t += dt
            ts.append(t)
            ps.append(pos.copy())
            vs.append(np.zeros(3))
            ys.append(yaw)
    t_arr, truth, vel_arr = np.array(ts), np.array(ps), np.array(vs)
    yaw_arr = wrap_deg_360(np.array(ys))
    noise = rng.standard_normal(truth.shape) * np.array([gps_std_m, gps_std_m, gps_std_m * 1.5])
    gps = truth + noise
    frame = mission_frame(assignment.mission)
    geo = frame.enu_to_geodetic(gps)
    vel_ned = enu_to_ned(vel_arr + rng.standard_normal(vel_arr.shape) * vel_std_m_s)
    yaw_meas = wrap_deg_360(yaw_arr + rng.standard_normal(len(yaw_arr)) * yaw_std_deg)
    positions = [
        VehiclePosition(
            vehicle_id="1",
            seq=k,
            time_s=float(t_arr[k]),
            latitude_deg=float(geo[k, 0]),
            longitude_deg=float(geo[k, 1]),
            altitude_amsl_m=float(geo[k, 2]),
            altitude_above_home_m=float(gps[k, 2]),
            velocity_ned_m_s=tuple(map(float, vel_ned[k])),
        )
        for k in range(len(t_arr))
    ]
    attitudes = [
        VehicleAttitude(
            vehicle_id="1",
            seq=k,
            time_s=float(t_arr[k]),
            roll_deg=0.0,
            pitch_deg=0.0,
            yaw_deg=float(yaw_meas[k]),
        )
        for k in range(len(t_arr))
    ]
    return Flight(t_arr, truth, gps, yaw_arr, positions, attitudes)


@pytest.fixture
def fly() -> Callable[..., Flight]:
    return simulate_flight
