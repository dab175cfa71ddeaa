"""The whole calculation of one mission: plans, predicted trajectory, MAVLink missions and exports.

Stateless (the calculation service holds nothing between requests): the same function serves
``mds calc`` and the ``mds/calc/run`` queryable, so both give the same products for the same mission.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from services.calculation.outputs import plan_files
from services.calculation.planner import PlanResult, plan_mission
from services.calculation.prediction import GuidanceParams, Prediction, WeatherModel, predict
from services.calculation.prediction.outputs import prediction_files
from shared.files import write_files_atomically
from shared.mavlink import export_files, translate
from shared.mavlink.translation import ACCEPTANCE_RADIUS_M, SETTLE_S
from shared.messages.mavlink import MavMission
from shared.messages.mission import MissionSpec

__all__ = ["CalcProducts", "Progress", "calculate", "write_outputs"]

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

    plan = plan_mission(
        mission, progress=lambda stage, f: report("planned" if stage == "done" else stage, 0.3 * f)
    )
    prediction = None
    segments = None
    if predict_trajectory:
        prediction = predict(plan.flight_plan, plan.measurement_plan, vehicle=mission.vehicle.model,
                             weather=weather, guidance=GuidanceParams(), reserve_fraction=reserve_fraction,
                             acceptance_radius_m=acceptance_radius_m,
                             progress=lambda f, _msg: report("trajectory", 0.3 + 0.5 * f))
        segments = [(f.first_waypoint, f.last_waypoint) for f in prediction.summary.flights]
    report("mavlink", 0.85)
    holds: float | dict[int, float] = SETTLE_S
    if prediction is not None:
        holds = {w.index: settle for w, settle in
                 zip(plan.flight_plan.waypoints, prediction.instructions.settle_s, strict=True)}
    if camera_items is None:
        camera_items = mission.vehicle.measurement_trigger == "autopilot"
    missions = translate(plan.flight_plan, plan.measurement_plan, mission, profile=profile,
                         max_items=max_items, camera_items=camera_items, segments=segments,
                         acceptance_radius_m=acceptance_radius_m, settle_s=holds)
    report("files", 0.9)
    files: dict[str, bytes | str] = dict(plan_files(plan))
    if prediction is not None:
        files.update(prediction_files(prediction))
    trajectory = prediction.geodetic if prediction is not None else None
    files.update(export_files(missions, plan.flight_plan, mission, trajectory))
    warnings = list(plan.warnings)
    if prediction is not None:
        warnings += prediction.summary.warnings
        if len(prediction.summary.flights) > 1:
            warnings.append(f"the mission needs {len(prediction.summary.flights)} batteries "
                            f"(reserve {reserve_fraction:.0%})")
    if len(missions) > (len(segments) if segments else 1):
        warnings.append(f"{len(missions)} uploads: a flight exceeds the vehicle's mission capacity")
    report("done", 1.0)
    return CalcProducts(mission=mission, plan=plan, missions=tuple(missions), prediction=prediction,
                        files=files, warnings=tuple(warnings))


def write_outputs(products: CalcProducts, out_dir: Path | str) -> list[Path]:
    """Write every product file into ``out_dir``, all or nothing."""
    return write_files_atomically(out_dir, products.files)
