"""Flown versus predicted: the report ``mds evaluate`` writes (evaluation.json) beside its plots.

Frames, times and units
-----------------------
* Positions and their errors are metres in the mission's local ENU frame (stereographic at the flight
  plan's take-off origin; ``up`` = altitude AMSL minus the origin's altitude AMSL). An error is
  ``flown - predicted``.
* ``*_vehicle_time_s`` is the vehicle's own clock (``VehiclePosition.time_s``, simulated time for a
  simulated vehicle); ``*_from_liftoff_s`` is the prediction's clock, seconds since predicted lift-off.
* The flown track is compared at ``flown time = liftoff_vehicle_time_s + t + time_offset_s`` with the
  prediction at ``t``: a positive offset means the flight ran late against the prediction after lift-off
  (the paper's slower real take-off, section 4.2).
* Yaw is compass yaw in degrees; yaw errors are wrapped to ``[-180, 180)``.
"""

from __future__ import annotations

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = [
    "AxisErrors",
    "DurationComparison",
    "EvaluationReport",
    "MeasurementComparison",
    "PositionErrors",
    "SpeedErrors",
    "TimeAlignment",
    "WaypointError",
    "YawErrors",
]

Vec3 = tuple[float, float, float]


class AxisErrors(MdsMessage):
    """Error statistics of one position axis over the compared samples (metres, flown - predicted)."""

    rms_m: float = Field(ge=0.0)
    max_abs_m: float = Field(ge=0.0)
    mean_m: float = Field(description="the bias")


class PositionErrors(MdsMessage):
    """Position errors per axis, horizontally and in 3D."""

    east: AxisErrors
    north: AxisErrors
    up: AxisErrors
    horizontal_rms_m: float = Field(ge=0.0)
    horizontal_max_m: float = Field(ge=0.0)
    rms_3d_m: float = Field(ge=0.0)
    max_3d_m: float = Field(ge=0.0)


class YawErrors(MdsMessage):
    """Compass yaw errors (degrees, flown - predicted, wrapped to [-180, 180))."""

    rms_deg: float = Field(ge=0.0)
    max_abs_deg: float = Field(ge=0.0)
    mean_deg: float
    source: str = Field(description="the recorded stream the flown yaw comes from")


class SpeedErrors(MdsMessage):
    """Groundspeed (horizontal speed) errors, metres per second (flown - predicted)."""

    rms_m_s: float = Field(ge=0.0)
    max_abs_m_s: float = Field(ge=0.0)
    mean_m_s: float
    flown_max_m_s: float = Field(ge=0.0)
    predicted_max_m_s: float = Field(ge=0.0)


class TimeAlignment(MdsMessage):
    """How the flown track was put on the prediction's clock."""

    liftoff_vehicle_time_s: float = Field(description="flown lift-off, aligned with the prediction's t = 0")
    touchdown_vehicle_time_s: float | None = Field(
        default=None, description="None: the recording ends airborne"
    )
    armed_vehicle_time_s: float | None = Field(default=None, description="first armed status, if recorded")
    liftoff_threshold_m: float = Field(
        gt=0.0, description="height above the ground level that marks lift-off"
    )
    ground_altitude_above_home_m: float = Field(description="flown altitude above home while on the ground")
    time_offset_s: float = Field(
        description="refinement after lift-off alignment that minimises position RMS"
    )
    offset_search_s: float = Field(ge=0.0, description="the offset was searched in [-this, +this]")
    offset_at_bound: bool = Field(description="the best offset lies on the search bound: timing differs more")
    position_rms_at_liftoff_alignment_m: float = Field(ge=0.0, description="3D RMS with a zero offset")
    compared_from_s: float = Field(description="first compared prediction time (s from lift-off)")
    compared_to_s: float = Field(description="last compared prediction time (s from lift-off)")
    compared_samples: int = Field(ge=1, description="flown positions compared (each at its own time)")


class DurationComparison(MdsMessage):
    """Lift-off to touch-down, flown against predicted (seconds)."""

    predicted_s: float = Field(ge=0.0)
    flown_s: float | None = Field(default=None, description="None: no touch-down in the recording")
    error_s: float | None = Field(default=None, description="flown - predicted")
    error_percent: float | None = Field(default=None, description="100 * error / predicted")


class WaypointError(MdsMessage):
    """The flight at one inspection waypoint, when the prediction is there."""

    index: int = Field(ge=0, description="waypoint index in the flight plan")
    inspection_id: str | None = None
    predicted_from_liftoff_s: float = Field(description="middle of the predicted hover (or arrival)")
    flown_vehicle_time_s: float = Field(description="the aligned flown time compared")
    error_enu_m: Vec3 = Field(description="flown - predicted position at that time")
    error_m: float = Field(ge=0.0)
    closest_approach_m: float = Field(ge=0.0, description="nearest the flown track came to the waypoint")
    yaw_error_deg: float | None = Field(default=None, description="flown yaw - waypoint yaw, wrapped")


class MeasurementComparison(MdsMessage):
    """Captures planned (measurement_plan.json) against what the recording holds."""

    planned_captures: int | None = Field(default=None, ge=0, description="None: no measurement_plan.json")
    camera_captures: int = Field(ge=0, description="successful CameraCapture messages")
    camera_captures_failed: int = Field(ge=0)
    controller_measurements: int = Field(ge=0, description="messages of the onboard measurement controller")
    captured_fraction: float | None = Field(
        default=None,
        ge=0.0,
        description="max(camera, controller) / planned; None without a plan or when 0 planned",
    )


class EvaluationReport(MdsMessage):
    """A flown mission compared with its prediction (paper section 4.2)."""

    SCHEMA = "mds.EvaluationReport/1"

    mission_id: str
    vehicle_id: str = Field(description="the recorded vehicle (bus id)")
    recording: str
    prediction_dir: str
    recording_complete: bool = Field(description="False: the recording was cut before it was finished")
    flight_index: int | None = None
    alignment: TimeAlignment
    duration: DurationComparison
    position: PositionErrors
    yaw: YawErrors | None = Field(default=None, description="None: no attitude nor heading recorded")
    groundspeed: SpeedErrors
    takeoff_offset_enu_m: Vec3 = Field(description="flown lift-off point minus the plan's take-off point")
    waypoints: tuple[WaypointError, ...] = ()
    measurements: MeasurementComparison
    plots: tuple[str, ...] = Field(default=(), description="PNG files written beside the report")
    warnings: tuple[str, ...] = ()
