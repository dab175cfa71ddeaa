"""The whole calculation of one mission: plans, predicted trajectory, MAVLink missions and exports.

Stateless (the calculation service holds nothing between requests): the same function serves
``mds calc`` and the ``mds/calc/run`` queryable, so both give the same products for the same mission.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from services.calculation.outputs import plan_files
from services.calculation.planner import PlanResult, plan_mission
from services.calculation.prediction import GuidanceParams, Prediction, WeatherModel, predict
from services.calculation.prediction.outputs import prediction_files
from shared.errors import InputError
from shared.files import write_files_atomically
from shared.mavlink import export_files, translate
from shared.mavlink.exports import EXPORT_PATTERNS
from shared.mavlink.translation import ACCEPTANCE_RADIUS_M, PROFILES, SETTLE_S
from shared.messages.mavlink import MavMission
from shared.messages.mission import MissionSpec
from shared.messages.plan import FlightPlan, MeasurementPlan
from shared.messages.trajectory import PredictionSummary

__all__ = [
    "DEFAULT_GUIDANCE_SOURCE", "CalcProducts", "Progress", "calculate", "flown_guidance", "write_outputs",
]

DEFAULT_GUIDANCE_SOURCE = "PX4 v1.16.0 defaults"
"""What the prediction flies without the vehicle's own parameters (:class:`GuidanceParams` defaults,
each one read from the v1.16.0 build over the parameter protocol)."""

Progress = Callable[[str, float], None]
"""Called with a stage name and the fraction done (0..1) of the whole calculation."""


@dataclass(frozen=True)
class CalcProducts:
    """Everything one calculation produced, and the files to write for it (name -> content)."""

    mission: MissionSpec
    plan: PlanResult
    missions: tuple[MavMission, ...]
    prediction: Prediction | None = None
    files: dict[str, bytes | str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    guidance: GuidanceParams = field(default_factory=GuidanceParams)
    """The autopilot parameters the prediction flew, the mission's speed items applied."""
    guidance_source: str = DEFAULT_GUIDANCE_SOURCE


def flown_guidance(mission: MissionSpec, vehicle: GuidanceParams, profile: str = "px4"
                   ) -> tuple[GuidanceParams, list[str]]:
    """The guidance the vehicle flies ``mission`` with: its parameters ``vehicle``, changed by the
    DO_CHANGE_SPEED items the translation writes (:attr:`shared.mavlink.translation.Profile.speed_types`),
    and warnings for what the mission asks that the vehicle will not do.

    PX4 flies the cruise speed (clamped to MPC_XY_VEL_MAX, FlightTaskAuto) on every leg after the
    take-off; its vertical speeds and yaw rate stay its parameters.
    """
    v = mission.vehicle
    warnings: list[str] = []
    types = PROFILES[profile].speed_types if profile in PROFILES else ()
    flown = vehicle
    if 1 in types:
        flown = replace(flown, mpc_xy_cruise_m_s=v.cruise_speed_m_s)
        if v.cruise_speed_m_s > vehicle.mpc_xy_vel_max_m_s:
            warnings.append(f"vehicle.cruise_speed_m_s {v.cruise_speed_m_s:g} m/s exceeds the vehicle's "
                            f"MPC_XY_VEL_MAX {vehicle.mpc_xy_vel_max_m_s:g} m/s: it flies "
                            f"{vehicle.mpc_xy_vel_max_m_s:g} m/s")
    if 2 in types and 3 in types:
        flown = replace(flown, mpc_z_v_auto_up_m_s=v.vertical_speed_m_s,
                        mpc_z_v_auto_dn_m_s=v.vertical_speed_m_s)
    elif max(vehicle.mpc_z_v_auto_up_m_s, vehicle.mpc_z_v_auto_dn_m_s) > v.vertical_speed_m_s:
        warnings.append(f"vehicle.vertical_speed_m_s {v.vertical_speed_m_s:g} m/s is not flown: a {profile} "
                        f"mission cannot set it, the vehicle climbs at MPC_Z_V_AUTO_UP "
                        f"{vehicle.mpc_z_v_auto_up_m_s:g} m/s and descends at MPC_Z_V_AUTO_DN "
                        f"{vehicle.mpc_z_v_auto_dn_m_s:g} m/s (its parameters; predicted so)")
    if vehicle.mpc_yawrauto_max_deg_s > v.yaw_rate_deg_s:
        warnings.append(f"vehicle.yaw_rate_deg_s {v.yaw_rate_deg_s:g} deg/s is not flown: no mission item "
                        f"sets it, the vehicle turns at up to MPC_YAWRAUTO_MAX "
                        f"{vehicle.mpc_yawrauto_max_deg_s:g} deg/s (its parameter; predicted so)")
    return flown, warnings


def calculate(
    mission: MissionSpec,
    *,
    profile: str = "px4",
    max_items: int | None = None,
    camera_items: bool | None = None,
    predict_trajectory: bool = True,
    weather: WeatherModel | None = None,
    reserve_fraction: float = 0.2,
    acceptance_radius_m: float = ACCEPTANCE_RADIUS_M,
    guidance: GuidanceParams | None = None,
    guidance_source: str = DEFAULT_GUIDANCE_SOURCE,
    progress: Progress | None = None,
) -> CalcProducts:
    """Plan a mission, predict how its vehicle flies it, and translate it for the autopilot.

    Parameters
    ----------
    mission
        A validated mission specification.
    profile, max_items, camera_items
        MAVLink translation options (see :func:`shared.mavlink.translate`); ``camera_items`` defaults
        to the vehicle's ``measurement_trigger`` (camera items only when the autopilot triggers).
    predict_trajectory, weather, reserve_fraction
        Predict the flown trajectory (PX4 guidance, point-mass model, the vehicle's APM from
        ``mission.vehicle.model``) and split it into battery flights keeping ``reserve_fraction``;
        the MAVLink missions follow that split.
    acceptance_radius_m
        The acceptance radius of inspection waypoints after long legs (shorter legs are accepted at
        once, :data:`shared.mavlink.translation.SETTLE_S`). The prediction decides how long each
        inspection waypoint is held before its captures (param 1); the uploaded mission carries those
        holds, so that the prediction and the mission describe the same flight. Without a prediction
        every hold is SETTLE_S.
    guidance, guidance_source
        The vehicle's autopilot parameters (read from it: :meth:`GuidanceParams.from_px4_params`) and
        where they came from; default PX4 v1.16.0's. The mission's speeds change them as its speed
        items do (:func:`flown_guidance`).
    progress
        Optional progress callback.

    Raises
    ------
    InputError
        The mission cannot be planned, predicted or translated; the message names the field.
    """

    def report(stage: str, fraction: float) -> None:
        if progress is not None:
            progress(stage, fraction)

    flown, speed_warnings = flown_guidance(mission, guidance or GuidanceParams(), profile)
    plan = plan_mission(
        mission, progress=lambda stage, f: report("planned" if stage == "done" else stage, 0.3 * f)
    )
    prediction = None
    if predict_trajectory:
        prediction = predict(plan.flight_plan, plan.measurement_plan, vehicle=mission.vehicle.model,
                             weather=weather, guidance=flown, reserve_fraction=reserve_fraction,
                             acceptance_radius_m=acceptance_radius_m,
                             progress=lambda f, _msg: report("trajectory", 0.3 + 0.5 * f))
    report("mavlink", 0.85)
    missions = flight_missions(plan.flight_plan, plan.measurement_plan, mission,
                               prediction.summary if prediction is not None else None, profile=profile,
                               max_items=max_items, camera_items=camera_items,
                               acceptance_radius_m=acceptance_radius_m)
    report("files", 0.9)
    files: dict[str, bytes | str] = dict(plan_files(plan))
    if prediction is not None:
        files.update(prediction_files(prediction))
        files["guidance.json"] = json.dumps({"source": guidance_source, "parameters": flown.to_px4_params()},
                                            indent=2) + "\n"
    trajectory = prediction.geodetic if prediction is not None else None
    files.update(export_files(missions, plan.flight_plan, mission, trajectory))
    warnings = list(plan.warnings) + speed_warnings
    if prediction is not None:
        warnings += prediction.summary.warnings
        if len(prediction.summary.flights) > 1:
            warnings.append(f"the mission needs {len(prediction.summary.flights)} batteries "
                            f"(reserve {reserve_fraction:.0%})")
    if len(missions) > (len(prediction.summary.flights) if prediction is not None else 1):
        warnings.append(f"{len(missions)} uploads: a flight exceeds the vehicle's mission capacity")
    report("done", 1.0)
    return CalcProducts(mission=mission, plan=plan, missions=tuple(missions), prediction=prediction,
                        files=files, warnings=tuple(warnings), guidance=flown,
                        guidance_source=guidance_source)


def flight_missions(
    flight_plan: FlightPlan,
    measurement_plan: MeasurementPlan,
    mission: MissionSpec,
    summary: PredictionSummary | None,
    *,
    profile: str = "px4",
    max_items: int | None = None,
    camera_items: bool | None = None,
    acceptance_radius_m: float = ACCEPTANCE_RADIUS_M,
) -> list[MavMission]:
    """The uploadable missions of a plan: one per battery flight of the prediction ``summary`` (each
    split again where it exceeds the vehicle's capacity), with the holds it predicted; without a
    prediction, one flight and SETTLE_S holds. ``mds calc`` and ``mds export`` both translate here."""
    segments = None
    holds: float | dict[int, float] = SETTLE_S
    if summary is not None:
        segments = [(f.first_waypoint, f.last_waypoint) for f in summary.flights]
        if summary.settle_s:
            if len(summary.settle_s) != len(flight_plan.waypoints):
                raise InputError(f"prediction summary: {len(summary.settle_s)} holds for a plan of "
                                 f"{len(flight_plan.waypoints)} waypoints (not this plan's prediction)")
            holds = {w.index: settle
                     for w, settle in zip(flight_plan.waypoints, summary.settle_s, strict=True)}
    if camera_items is None:
        camera_items = mission.vehicle.measurement_trigger == "autopilot"
    return translate(flight_plan, measurement_plan, mission, profile=profile, max_items=max_items,
                     camera_items=camera_items, segments=segments, acceptance_radius_m=acceptance_radius_m,
                     settle_s=holds)


def write_outputs(products: CalcProducts, out_dir: Path | str) -> list[Path]:
    """Write every product file into ``out_dir``, all or nothing, and remove the MAVLink exports of an
    earlier calculation that this one no longer has (another battery split)."""
    return write_files_atomically(out_dir, products.files, prune=EXPORT_PATTERNS)
