"""Flight plan and measurement plan: what the calculation hands to trajectory, MAVLink and sensors.

Frames and units
----------------
* ``position_enu_m`` / ``point_enu_m`` are metres in the local East-North-Up frame of the mission: a
  WGS-84 stereographic projection centred at the take-off point (:class:`PlanOrigin`), ``up`` = height
  above take-off. ``latitude_deg`` / ``longitude_deg`` / ``height_above_takeoff_m`` give the same point
  geodetically; its altitude above mean sea level is ``origin.altitude_amsl_m + height_above_takeoff_m``.
* ``yaw_deg`` is the drone's compass yaw, degrees clockwise from north in ``[0, 360)``. The sensor looks
  along the drone's nose: the gimbal pan is fixed at zero.
* ``tilt_deg`` is the gimbal pitch, degrees in ``[-90, 90]``, positive up, ``-90`` straight down.
* Durations are seconds (``hover_s``, ``duration_s``, ``period_s``).

Waypoint indices are positions in :attr:`FlightPlan.waypoints` (0 = take-off, last = landing); legs
join consecutive waypoints. Samples the drone cannot measure are not flown but listed in
:attr:`FlightPlan.rejected` with the reasons, so the author can change the definition.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = [
    "REASON_CODES",
    "FlightPlan",
    "Leg",
    "MeasurementPlan",
    "PlanOrigin",
    "ProcessOptics",
    "Reason",
    "RejectedSample",
    "SamplingTarget",
    "SensorAction",
    "Waypoint",
    "WaypointMeasurements",
]

Vec3 = tuple[float, float, float]

ReasonCode = Literal[
    "no_solution",  # the strategy has no waypoint for this sample (surface faces away, ray parallel...)
    "yaw_undefined",  # the normal is vertical, so a normal yaw does not exist
    "inside_solid",  # the waypoint lies inside an inspected shape, obstacle or no-fly volume
    "too_close",  # the waypoint is closer than the safety margin to a solid
    "below_min_standoff",  # the waypoint is nearer its own shape than the inspection's min standoff
    "outside_standoff_band",  # along its line of sight no waypoint keeps the sub-figure inside the band
    "below_min_height",  # the waypoint is below the vehicle's minimum height above take-off
    "occluded",  # the line of sight to the sampling point crosses a shape or obstacle
    "self_occluded",  # the sensor looks up from below: the airframe is in its own line of sight
    "tilt_out_of_range",  # the gimbal cannot reach the tilt
    "leg_collision",  # a leg crosses a solid or passes closer than the safety margin
]
REASON_CODES: tuple[str, ...] = ReasonCode.__args__  # type: ignore[attr-defined]


class PlanOrigin(MdsMessage):
    """The take-off point, origin of the local ENU frame (degrees; altitude above mean sea level)."""

    latitude_deg: float = Field(ge=-90.0, le=90.0)
    longitude_deg: float = Field(ge=-180.0, le=180.0)
    altitude_amsl_m: float
    projection: Literal["stereographic"] = "stereographic"


class Reason(MdsMessage):
    """Why something is not attainable: a stable code and a sentence for the author."""

    code: ReasonCode
    detail: str
    obstacle_id: str | None = Field(default=None, description="the shape or obstacle involved, if any")


class SamplingTarget(MdsMessage):
    """A sampling point a waypoint illuminates."""

    inspection_id: str
    subfigure: str
    process_id: str
    sample_index: int = Field(ge=0, description="index of the sample within its sub-figure and process")
    point_enu_m: Vec3
    normal_enu: Vec3 | None = Field(default=None, description="outward unit normal; None where undefined")


class Waypoint(MdsMessage):
    """A position the drone reaches, its attitude there and what it measures."""

    index: int = Field(ge=0)
    role: Literal["takeoff", "inspection", "via", "landing"]
    position_enu_m: Vec3
    latitude_deg: float = Field(ge=-90.0, le=90.0)
    longitude_deg: float = Field(ge=-180.0, le=180.0)
    height_above_takeoff_m: float
    yaw_deg: float = Field(ge=0.0, lt=360.0)
    tilt_deg: float = Field(ge=-90.0, le=90.0)
    hover_s: float = Field(ge=0.0, description="time to stay still here: the longest measurement")
    inspection_id: str | None = None
    targets: tuple[SamplingTarget, ...] = ()
    process_ids: tuple[str, ...] = ()
    standoff_m: float | None = Field(
        default=None,
        description="distance from the waypoint to the nearest point of its first target's sub-figure (m), "
        "inside the inspection's standoff band",
    )


class Leg(MdsMessage):
    """The straight flight from waypoint ``start`` to waypoint ``end`` (= ``start + 1``).

    The drone turns from ``yaw_start_deg`` to ``yaw_end_deg`` and sets ``tilt_end_deg`` on the way;
    ``changed_controls`` lists what changes, the quantity the visit patterns minimise.
    """

    index: int = Field(ge=0)
    start: int = Field(ge=0)
    end: int = Field(ge=0)
    kind: Literal["takeoff", "inspection", "transit", "landing"]
    length_m: float = Field(ge=0.0)
    yaw_start_deg: float = Field(ge=0.0, lt=360.0)
    yaw_end_deg: float = Field(ge=0.0, lt=360.0)
    tilt_end_deg: float = Field(ge=-90.0, le=90.0)
    changed_controls: tuple[Literal["east", "north", "up", "yaw", "tilt"], ...] = ()
    collision_free: bool = True
    issues: tuple[Reason, ...] = ()


class RejectedSample(MdsMessage):
    """A sample that cannot be measured, its candidate waypoint (if one exists) and why."""

    target: SamplingTarget
    position_enu_m: Vec3 | None = None
    yaw_deg: float | None = None
    tilt_deg: float | None = None
    reasons: tuple[Reason, ...] = Field(min_length=1)


class FlightPlan(MdsMessage):
    """Ordered waypoints from take-off to landing and the legs joining them."""

    SCHEMA = "mds.FlightPlan/2"

    mission_id: str
    vehicle_id: str
    origin: PlanOrigin
    waypoints: tuple[Waypoint, ...] = Field(min_length=2)
    legs: tuple[Leg, ...]
    rejected: tuple[RejectedSample, ...] = ()
    total_length_m: float = Field(ge=0.0)
    total_hover_s: float = Field(ge=0.0)
    warnings: tuple[str, ...] = ()

    def standing_at(self, heading_deg: float) -> FlightPlan:
        """This plan for a vehicle standing at its take-off facing ``heading_deg`` (compass degrees; the
        take-off waypoint's yaw, which the prediction starts from): what a flown vehicle's heading at
        arming says where the mission's ``takeoff.heading_deg`` guessed."""
        first = self.waypoints[0].model_copy(update={"yaw_deg": float(heading_deg) % 360.0})
        return self.model_copy(update={"waypoints": (first, *self.waypoints[1:])})


class SensorAction(MdsMessage):
    """One sensor's captures at a waypoint: ``captures`` shots every ``period_s`` from arrival."""

    sensor_id: str
    process_id: str
    inspection_id: str
    subfigure: str
    start_offset_s: float = Field(default=0.0, ge=0.0, description="after the waypoint is reached")
    duration_s: float = Field(ge=0.0)
    period_s: float = Field(gt=0.0)
    captures: int = Field(ge=1)


class WaypointMeasurements(MdsMessage):
    """What the sensors do at one waypoint of the flight plan."""

    waypoint_index: int = Field(ge=0)
    hover_s: float = Field(ge=0.0)
    actions: tuple[SensorAction, ...] = Field(min_length=1)


class ProcessOptics(MdsMessage):
    """What a camera with known optics achieves in one measurement process, seen square-on from each of
    its waypoints' standoffs (:mod:`shared.cameras`): the detail (ground sample distance, mm per pixel,
    finest and coarsest) and the overlap of neighbouring images (at least, both ways) at the inspection's
    middle standoff, against what the process asked."""

    inspection_id: str
    process_id: str
    sensor_id: str
    waypoints: int = Field(ge=0)
    spacing_m: float | None = Field(default=None, description="the process's linear sampling distance")
    overlap_pct: float | None = Field(default=None, description="at the middle standoff, with spacing_m")
    overlap_asked_pct: float | None = None
    gsd_min_mm: float | None = None
    gsd_max_mm: float | None = None
    gsd_asked_mm: float | None = None
    waypoints_coarser: int = Field(default=0, ge=0, description="waypoints farther than gsd_asked_mm allows")


class MeasurementPlan(MdsMessage):
    """Per waypoint, the sensor actions of the mission (waypoints without any are omitted); ``optics``
    per process of a camera whose optics are known."""

    SCHEMA = "mds.MeasurementPlan/2"

    mission_id: str
    vehicle_id: str
    sensor_ids: tuple[str, ...]
    items: tuple[WaypointMeasurements, ...]
    total_captures: int = Field(ge=0)
    optics: tuple[ProcessOptics, ...] = ()
