"""Measurements of the onboard measurement controller, its warnings, its assignment ack and coverage.

Frames and units: ``time_s`` is vehicle time (the telemetry's clock); positions are WGS-84 degrees with
altitudes above mean sea level and above home (m), and local ENU metres of the mission frame
(``position_enu_m``, stereographic at take-off, see :mod:`shared.geodesy`). Angles are degrees: yaw is
compass yaw clockwise from north in ``[0, 360)``, tilt is the gimbal pitch, positive up.

A sampling point is named by :func:`sampling_point_id`: ``<inspection>/<process>/<subfigure>/<index>``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.messages.base import MdsMessage
from shared.messages.plan import SamplingTarget

__all__ = [
    "COVERAGE_REASONS",
    "WARNING_CODES",
    "AssignmentAck",
    "CoverageReport",
    "Measurement",
    "MeasurementDelivery",
    "MeasurementReceipt",
    "MeasurementWarning",
    "PointCoverage",
    "sampling_point_id",
]

Vec3 = tuple[float, float, float]

WarningCode = Literal[
    "unknown_sensor",  # the plan asks for a sensor the vehicle does not carry; its actions are dropped
    "invalid_assignment",  # the assignment is inconsistent (waypoint index out of range, other vehicle)
    "no_assignment",  # navigation or captures arrive, but no measurement plan is loaded
    "time_backwards",  # a sample older than the previous one of its stream: dropped
    "gps_outlier",  # a position fix failed the innovation gate: dropped
    "inertial_outlier",  # a velocity or attitude sample failed its gate: dropped
    "filter_reset",  # the filter restarted from the measurements (after a gap or repeated rejections)
    "navigation_lost",  # no navigation data for longer than the timeout: no triggering meanwhile
    "navigation_resumed",
    "unplanned_capture",  # an autopilot capture that matches no pending planned capture: not recorded
    "duplicate_capture",  # an autopilot capture already recorded (same image index): ignored
    "capture_failed",  # the autopilot reported a failed capture
    "render_failed",  # the simulated sensor could not produce the image or its file
]
WARNING_CODES: tuple[str, ...] = WarningCode.__args__  # type: ignore[attr-defined]

CoverageReason = Literal[
    "captured",
    "sensor_not_carried",  # the vehicle has no such sensor
    "waypoint_not_reached",  # the vehicle never came within the acceptance radius
    "yaw_not_coherent",  # within the radius, but never with the yaw inside the tolerance
    "not_steady",  # within the radius and yaw, but never slow enough
    "incomplete",  # some but not all of the planned captures of its process were taken
    "not_flown",  # no navigation data at all (nothing known about the flight)
]
COVERAGE_REASONS: tuple[str, ...] = CoverageReason.__args__  # type: ignore[attr-defined]


def sampling_point_id(target: SamplingTarget) -> str:
    """The stable name of a sampling point: ``<inspection>/<process>/<subfigure>/<sample_index>``."""
    return f"{target.inspection_id}/{target.process_id}/{target.subfigure}/{target.sample_index}"


class Measurement(MdsMessage):
    """One measurement (a still image, a thermal image or a video frame), saved and georeferenced.

    ``trigger`` says who fired the sensor: the onboard controller (DJI/NUC path) or the autopilot's
    camera item (Bebop path). ``capture_index`` counts the captures of one sensor action at one
    waypoint from 0; ``(waypoint_index, sensor_id, process_id, capture_index)`` is unique in a flight.
    ``planned_point_ids`` are the sampling points the plan aims this capture at;
    ``seen_point_ids`` those the simulated sensor actually sees (in frame and not occluded).
    ``position_std_m`` is the navigation filter's 1-sigma horizontal position uncertainty.
    """

    SCHEMA = "mds.Measurement/1"

    mission_id: str
    vehicle_id: str
    seq: int = Field(ge=0, description="counts this controller's measurements of the mission from 0")
    sensor_id: str
    sensor_kind: Literal["optical", "thermal", "video"]
    process_id: str
    trigger: Literal["controller", "autopilot"]
    waypoint_index: int = Field(ge=0)
    capture_index: int = Field(ge=0)
    time_s: float = Field(ge=0)
    latitude_deg: float = Field(ge=-90, le=90)
    longitude_deg: float = Field(ge=-180, le=180)
    altitude_amsl_m: float
    altitude_above_home_m: float
    position_enu_m: Vec3
    position_std_m: float | None = Field(default=None, ge=0)
    yaw_deg: float = Field(ge=0, lt=360)
    tilt_deg: float = Field(ge=-90, le=90)
    roll_deg: float | None = None
    pitch_deg: float | None = None
    planned_point_ids: tuple[str, ...] = ()
    seen_point_ids: tuple[str, ...] = ()
    width_px: int = Field(gt=0)
    height_px: int = Field(gt=0)
    file_path: str = Field(description="the image (PNG); its georeference sidecar is the same name .json")
    image_index: int | None = Field(default=None, description="the autopilot's image index (autopilot path)")


class MeasurementDelivery(MdsMessage):
    """A measurement handed to the flight recorder, until it answers (the controller's outbox).

    The same measurement may come again (a receipt lost, a restart): the recorder keeps it once, by
    ``(mission_id, seq)``. ``pending``: captures the controller has taken and not yet delivered, this
    one excluded, so the recorder knows more are coming (rendering may trail the flight).
    """

    SCHEMA = "mds.MeasurementDelivery/1"

    measurement: Measurement
    pending: int = Field(ge=0)


class MeasurementReceipt(MdsMessage):
    """The recorder's answer to a :class:`MeasurementDelivery`: ``recorded`` (now or before:
    ``duplicate``), or not, and why (no recording of that mission is open)."""

    SCHEMA = "mds.MeasurementReceipt/1"

    mission_id: str
    vehicle_id: str
    seq: int = Field(ge=0)
    recorded: bool
    duplicate: bool = False
    detail: str = ""


class MeasurementWarning(MdsMessage):
    """Something the measurement controller could not do as planned; the loop keeps running."""

    SCHEMA = "mds.MeasurementWarning/1"

    vehicle_id: str
    mission_id: str | None = None
    code: WarningCode
    detail: str
    time_s: float | None = Field(default=None, description="vehicle time of the sample concerned")


class AssignmentAck(MdsMessage):
    """The controller's answer to a :class:`~shared.messages.vehicle.MeasurementAssignment`.

    ``loaded``: the plan is active (possibly without the actions of sensors it lacks); ``ok``: loaded
    and complete. ``already_loaded``: the same mission was assigned before (its progress is kept).
    """

    SCHEMA = "mds.AssignmentAck/1"

    mission_id: str
    vehicle_id: str
    ok: bool
    loaded: bool
    already_loaded: bool = False
    planned_captures: int = Field(ge=0, description="captures the controller will take")
    unsupported_sensor_ids: tuple[str, ...] = ()
    detail: str


class PointCoverage(MdsMessage):
    """Whether one sampling point of the plan was captured, and if not, why."""

    point_id: str
    inspection_id: str
    process_id: str
    subfigure: str
    sample_index: int = Field(ge=0)
    sensor_id: str
    waypoint_index: int = Field(ge=0)
    point_enu_m: Vec3
    captured: bool
    reason: CoverageReason
    detail: str = ""
    planned_captures: int = Field(ge=0)
    taken_captures: int = Field(ge=0)
    seen: bool | None = Field(default=None, description="seen in at least one image (None: not captured)")
    measurement_seqs: tuple[int, ...] = ()
    closest_approach_m: float | None = Field(default=None, ge=0)


class CoverageReport(MdsMessage):
    """Every sampling point of a flight's plan, captured or missed with the reason."""

    SCHEMA = "mds.CoverageReport/1"

    mission_id: str
    vehicle_id: str
    planned_points: int = Field(ge=0)
    captured_points: int = Field(ge=0)
    missed_points: int = Field(ge=0)
    seen_points: int = Field(ge=0)
    measurements: int = Field(ge=0)
    missed_by_reason: dict[str, int] = Field(default_factory=dict)
    points: tuple[PointCoverage, ...] = ()
