"""Trajectory prediction: flight plan -> PX4-like instructions -> point-mass trajectory -> assessment.

Entry points: :func:`predict` and :func:`write_prediction_outputs`. Pure: no bus, no MAVLink.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calculation.prediction.apm import CATALOG, ApmModel, resolve_vehicle
from services.calculation.prediction.assess import path_length_m, split_flights
from services.calculation.prediction.guidance import GuidanceParams
from services.calculation.prediction.instructions import (
    Instruction,
    InstructionSet,
    Route,
    VehicleFrame,
    build_instructions,
)
from services.calculation.prediction.integrate import FLAG_ROTOR_SPEED, FLAG_TILT, Samples, integrate
from services.calculation.prediction.outputs import write_prediction_outputs
from services.calculation.prediction.weather import WeatherModel
from shared.errors import InputError
from shared.geodesy import LocalFrame, deg_to_dege7, dege7_to_deg, px4_local_position
from shared.messages.plan import FlightPlan, MeasurementPlan
from shared.messages.trajectory import PredictionSummary

__all__ = [
    "CATALOG",
    "ApmModel",
    "GuidanceParams",
    "Instruction",
    "Prediction",
    "Route",
    "WeatherModel",
    "predict",
    "predict_route",
    "resolve_vehicle",
    "route_from_plan",
    "vehicle_frame",
    "write_prediction_outputs",
]

Progress = Callable[[float, str], None]


@dataclass(frozen=True, slots=True)
class Prediction:
    """A predicted mission: the samples (numpy), the instructions, ``geodetic (N, 3)`` (lat, lon deg,
    altitude AMSL m) and the summary message."""

    samples: Samples
    instructions: InstructionSet
    geodetic: NDArray[np.float64]
    summary: PredictionSummary
    route: Route


def route_from_plan(plan: FlightPlan, measurements: MeasurementPlan | None = None) -> Route:
    """The plan as arrays; a waypoint's hold is the longer of its ``hover_s`` and its measurement hover."""
    hold = np.array([w.hover_s for w in plan.waypoints], dtype=float)
    if measurements is not None:
        for item in measurements.items:
            if item.waypoint_index >= len(hold):
                raise InputError(f"measurement plan: waypoint_index {item.waypoint_index} is beyond the "
                                 f"{len(hold)} waypoints of the flight plan")
            hold[item.waypoint_index] = max(hold[item.waypoint_index], item.hover_s)
    return Route(
        positions_enu_m=np.array([w.position_enu_m for w in plan.waypoints], dtype=float),
        yaw_deg=np.array([w.yaw_deg for w in plan.waypoints], dtype=float),
        hold_s=hold,
        roles=tuple(w.role for w in plan.waypoints),
        vehicle=vehicle_frame(plan),
    )


def vehicle_frame(plan: FlightPlan) -> VehicleFrame:
    """The waypoints as PX4 flies them: the uploaded coordinates (degE7, the height as a float32) in its
    local frame about its home, the take-off waypoint; and the map from that frame's metres to the plan's,
    from two 100 m probes (the two projections differ by a scale per direction, constant to a millimetre
    over a few kilometres)."""
    wps = plan.waypoints
    lat = dege7_to_deg(deg_to_dege7([w.latitude_deg for w in wps]))
    lon = dege7_to_deg(deg_to_dege7([w.longitude_deg for w in wps]))
    home_lat, home_lon = wps[0].latitude_deg, wps[0].longitude_deg
    up = np.array([w.height_above_takeoff_m for w in wps], dtype=np.float32).astype(float)
    positions = np.column_stack([px4_local_position(lat, lon, home_lat, home_lon), up])
    positions[0, :2] = 0.0  # the vehicle starts from its home, not from the rounded take-off item
    frame = LocalFrame(plan.origin.latitude_deg, plan.origin.longitude_deg, plan.origin.altitude_amsl_m)
    step = 100.0 / 111_000.0  # about 100 m
    east = step / max(math.cos(math.radians(home_lat)), 0.1)
    probes = np.array([[home_lat, home_lon], [home_lat, home_lon + east], [home_lat + step, home_lon]])
    in_px4 = px4_local_position(probes[:, 0], probes[:, 1], home_lat, home_lon)
    in_plan = frame.geodetic_to_enu(np.column_stack([probes, np.full(3, plan.origin.altitude_amsl_m)]))[:, :2]
    to_plan = np.eye(3)
    to_plan[:2, :2] = (in_plan[1:] - in_plan[0]).T @ np.linalg.inv((in_px4[1:] - in_px4[0]).T)
    # the vehicle flies the coordinates: they must be the plan's positions (to their rounding)
    plan_m = np.array([w.position_enu_m for w in wps], dtype=float)
    off = np.linalg.norm(plan_m[0] + (positions - positions[0]) @ to_plan.T - plan_m, axis=1)
    if off[1:].max(initial=0.0) > 0.5:
        k = int(np.argmax(off[1:])) + 1
        raise InputError(f"flight plan waypoint {k}: its latitude, longitude and height above take-off are "
                         f"{off[k]:.2f} m from its position_enu_m")
    return VehicleFrame(positions, to_plan)


def _checked(vehicle: str | ApmModel, reserve_fraction: float, dt_s: float) -> ApmModel:
    if not (0.0 <= reserve_fraction < 1.0):
        raise InputError(f"reserve_fraction must be in [0, 1), got {reserve_fraction!r}")
    if not (math.isfinite(dt_s) and 0.0 < dt_s <= 1.0):
        raise InputError(f"dt_s must be in (0, 1] s, got {dt_s!r}")
    return resolve_vehicle(vehicle)


def predict_route(route: Route, *, vehicle: str | ApmModel, weather: WeatherModel | None = None,
                  guidance: GuidanceParams | None = None, dt_s: float = 0.01,
                  progress: Progress | None = None, acceptance_radius_m: float | None = None,
                  settle_s: Sequence[float] | None = None, track: bool = True,
                  ) -> tuple[InstructionSet, Samples, list[str]]:
    """Instructions and samples for a :class:`Route` (no geodesy, no split): the core of :func:`predict`."""
    apm = resolve_vehicle(vehicle)
    weather = weather or WeatherModel()
    guidance = guidance or GuidanceParams()
    p = np.asarray(route.positions_enu_m)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2 or not np.all(np.isfinite(p)):
        raise InputError(f"route positions_enu_m must be finite (N >= 2, 3) rows, got shape {p.shape}")
    ins = build_instructions(route, guidance, apm, weather, progress, acceptance_radius_m, track, settle_s)
    tilt_max = min(guidance.mpc_tiltmax_air_deg, apm.max_tilt_deg)
    samples = integrate(ins, apm, weather, tilt_max, dt_s, progress)
    return ins, samples, list(ins.warnings)


def predict(plan: FlightPlan, measurements: MeasurementPlan | None = None, *, vehicle: str | ApmModel,
            weather: WeatherModel | None = None, guidance: GuidanceParams | None = None, dt_s: float = 0.01,
            reserve_fraction: float = 0.2, progress: Progress | None = None,
            acceptance_radius_m: float | None = None, settle_s: Sequence[float] | None = None) -> Prediction:
    """Predict how a PX4 multicopter flies ``plan`` and whether it fits its battery.

    Parameters
    ----------
    plan, measurements
        The flight plan and (optionally) the measurement plan, whose hover times lengthen the holds.
    vehicle
        A catalog model name (``VehicleSpec.model``: ``dji_s1000``, ``parrot_bebop2``,
        ``generic_quad_5kg``) or an :class:`ApmModel`.
    weather, guidance
        Wind (default still air) and PX4 parameters (default PX4 v1.16).
    dt_s
        Sample step (s).
    reserve_fraction
        Battery share kept in reserve: a flight may use ``(1 - reserve_fraction) * battery_energy_wh``.
    progress
        Called as ``progress(fraction, message)`` while computing.

    Raises
    ------
    shared.errors.InputError
        An unknown vehicle, a vehicle that cannot hover, non-positive parameters, bad ``dt_s``.
    """
    apm = _checked(vehicle, reserve_fraction, dt_s)
    weather = weather or WeatherModel()
    guidance = guidance or GuidanceParams()
    route = route_from_plan(plan, measurements)
    ins, s, warnings = predict_route(route, vehicle=apm, weather=weather, guidance=guidance, dt_s=dt_s,
                                     progress=progress, acceptance_radius_m=acceptance_radius_m,
                                     settle_s=settle_s)
    frame = LocalFrame(plan.origin.latitude_deg, plan.origin.longitude_deg, plan.origin.altitude_amsl_m)
    geodetic = frame.enu_to_geodetic(s.position_enu_m)
    flagged = int(np.count_nonzero(s.flags))
    if np.any(s.flags & FLAG_ROTOR_SPEED):
        warnings.append(f"{int(np.count_nonzero(s.flags & FLAG_ROTOR_SPEED))} samples need more than the "
                        f"maximum rotor speed ({apm.max_rotor_speed_rad_s:.0f} rad/s); first at t = "
                        f"{s.t_s[np.argmax(s.flags & FLAG_ROTOR_SPEED > 0)]:.2f} s")
    if np.any(s.flags & FLAG_TILT):
        warnings.append(f"{int(np.count_nonzero(s.flags & FLAG_TILT))} samples need more tilt than the "
                        f"limit; first at t = {s.t_s[np.argmax(s.flags & FLAG_TILT > 0)]:.2f} s")
    usable = apm.battery_energy_wh * (1.0 - reserve_fraction)

    @functools.cache
    def ferry_out(first: int) -> tuple[float, float]:
        pts = route.positions_enu_m
        out = Route(np.array([pts[0], pts[first]]), np.array([route.yaw_deg[0], route.yaw_deg[first]]),
                    np.zeros(2), ("takeoff", "inspection"))
        io, so, _ = predict_route(out, vehicle=apm, weather=weather, guidance=guidance, dt_s=0.05,
                                  acceptance_radius_m=acceptance_radius_m)
        reach = io.arrival_s[1]  # the flight goes on with the mission from there
        return float(reach), float(np.interp(reach, so.t_s, so.energy_wh))

    @functools.cache
    def ferry_back(last: int) -> tuple[float, float]:
        pts = route.positions_enu_m
        back = Route(np.array([pts[last], pts[-1]]), np.array([route.yaw_deg[last], route.yaw_deg[-1]]),
                     np.zeros(2), ("inspection", "landing"))
        _, sb, _ = predict_route(back, vehicle=apm, weather=weather, guidance=guidance, dt_s=0.05,
                                 acceptance_radius_m=acceptance_radius_m)
        return float(sb.t_s[-1]), float(sb.energy_wh[-1])

    def ferry(first: int, last: int) -> tuple[float, float, float, float]:
        return ferry_out(first) + ferry_back(last)

    flights = split_flights(s, ins.arrival_s, ins.departure_s, usable, ferry, warnings)
    cruise = min(guidance.mpc_xy_cruise_m_s, apm.max_speed_h_m_s)
    summary = PredictionSummary(
        mission_id=plan.mission_id,
        vehicle_id=plan.vehicle_id,
        vehicle_model=apm.name,
        duration_s=float(s.t_s[-1]),
        path_length_m=path_length_m(s),
        max_speed_m_s=float(np.linalg.norm(s.velocity_enu_m_s, axis=1).max()),
        energy_wh=float(s.energy_wh[-1]),
        battery_energy_wh=apm.battery_energy_wh,
        reserve_fraction=reserve_fraction,
        constant_speed_estimate_s=float(np.linalg.norm(np.diff(route.positions_enu_m, axis=0), axis=1).sum()
                                        / cruise + route.hold_s.sum()),
        dt_s=dt_s,
        samples=len(s.t_s),
        limit_flagged_samples=flagged,
        flights=flights,
        settle_s=tuple(float(x) for x in ins.settle_s),
        warnings=tuple(warnings),
    )
    if progress is not None:
        progress(1.0, "prediction done")
    return Prediction(s, ins, geodetic, summary, route)
