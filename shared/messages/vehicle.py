"""Vehicle state, attitude, camera events and commands: what the drone interface says and hears.

Times: ``time_s`` is vehicle time since boot as the autopilot reports it (simulated time for a
simulated vehicle); ``ground_unix_ns`` is the drone interface's wall clock when it received the data.
Angles in degrees; yaw is compass yaw, clockwise from north in ``[0, 360)``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.messages.base import MdsMessage
from shared.messages.mavlink import MavMission
from shared.messages.mission import MissionSpec
from shared.messages.plan import FlightPlan, MeasurementPlan

__all__ = [
    "CameraCapture",
    "CapturesRequest",
    "FlightCaptures",
    "FlightPhase",
    "MeasurementAssignment",
    "ParametersRequest",
    "VehicleAttitude",
    "VehicleCommand",
    "VehicleCommandReply",
    "VehicleParameters",
    "VehicleStatus",
]

FlightPhase = Literal["disconnected", "idle", "uploading", "ready", "flying", "landed", "lost"]
"""``idle``: connected, no MDS mission; ``ready``: verified mission aboard, on the ground;
``flying``: armed and executing; ``landed``: the mission ended on the ground; ``lost``: link silent."""


class VehicleStatus(MdsMessage):
    """A vehicle as the drone interface sees it; published on every change and at 1 Hz.

    A link loss shows as ``phase`` ``lost`` (``connected`` false, ``link_losses`` counted up); when the
    heartbeat comes back the phase is the one before the loss again and ``last_outage_s`` says how long
    the link was silent. ``ready_to_arm``/``not_ready``: what a ground station waits for before arming.
    """

    SCHEMA = "mds.VehicleStatus/2"

    vehicle_id: str
    seq: int = Field(ge=0)
    ground_unix_ns: int
    phase: FlightPhase
    connected: bool
    system_id: int | None = None
    armed: bool = False
    mode: str = "UNKNOWN"
    landed: bool | None = None
    mission_id: str | None = Field(default=None, description="the MDS mission aboard, if MDS uploaded it")
    mission_items: int = Field(default=0, ge=0)
    current_seq: int | None = None
    reached_seq: int | None = None
    mission_finished: bool = False
    battery_remaining: float | None = Field(default=None, ge=0, le=1)
    battery_voltage_v: float | None = None
    heartbeat_age_s: float | None = None
    recording: str | None = Field(default=None, description="path of the flight's MCAP recording")
    ready_to_arm: bool = Field(default=False, description="home position, 3D GPS fix, pre-arm checks passed")
    not_ready: str | None = Field(default=None, description="why the vehicle may not arm yet (None: ready)")
    link_losses: int = Field(default=0, ge=0, description="times the link went silent since it was opened")
    last_outage_s: float | None = Field(
        default=None, ge=0, description="wall seconds without heartbeat of the latest link loss that ended"
    )
    camera_images: int = Field(
        default=0, ge=0, description="distinct images the cameras reported this flight"
    )
    camera_images_missing: int = Field(
        default=0, ge=0, description="image indices not reported (yet): asked for again from the camera"
    )
    detail: str = ""


class VehicleAttitude(MdsMessage):
    """Attitude as the autopilot reports it (ATTITUDE), degrees."""

    SCHEMA = "mds.VehicleAttitude/1"

    vehicle_id: str
    seq: int = Field(ge=0)
    time_s: float = Field(ge=0)
    roll_deg: float
    pitch_deg: float
    yaw_deg: float = Field(ge=0, lt=360)


class CameraCapture(MdsMessage):
    """A picture the vehicle's own camera took (CAMERA_IMAGE_CAPTURED), geotagged by the vehicle."""

    SCHEMA = "mds.CameraCapture/1"

    vehicle_id: str
    camera_component: int
    image_index: int
    time_s: float = Field(ge=0)
    latitude_deg: float = Field(ge=-90, le=90)
    longitude_deg: float = Field(ge=-180, le=180)
    altitude_amsl_m: float
    altitude_above_home_m: float
    success: bool


class CapturesRequest(MdsMessage):
    """Ask the drone interface for the camera captures of the flight under way (queryable
    ``mds/vehicles/<id>/captures``): per camera component, only those after ``after_index`` (the
    asker has every image up to it); a camera not named: all of its images this flight."""

    SCHEMA = "mds.CapturesRequest/1"

    after_index: dict[int, int] = Field(default_factory=dict)


class FlightCaptures(MdsMessage):
    """The camera captures of a vehicle's flight under way (or last flown), in the order they came."""

    SCHEMA = "mds.FlightCaptures/1"

    vehicle_id: str
    mission_id: str | None = None
    captures: tuple[CameraCapture, ...] = ()


class VehicleCommand(MdsMessage):
    """A request to the drone interface for one vehicle (queryable ``mds/vehicles/<id>/cmd``).

    ``upload`` sends, reads back and compares ``mission`` (refused while the vehicle flies another
    mission unless ``force``); ``start`` arms and starts the uploaded mission — the definition service
    sends it only for a mission its pilot accepted; ``rtl``/``land``/``pause``/``resume`` act at once;
    ``status`` only answers.
    """

    SCHEMA = "mds.VehicleCommand/7"

    kind: Literal["upload", "start", "pause", "resume", "rtl", "land", "status"]
    mission_id: str | None = None
    mission: MavMission | None = None
    assignment: MeasurementAssignment | None = Field(
        default=None, description="handed to the onboard measurement controller with the upload"
    )
    force: bool = False
    requested_by: str = Field(min_length=1)


class VehicleCommandReply(MdsMessage):
    SCHEMA = "mds.VehicleCommandReply/2"

    ok: bool
    detail: str
    status: VehicleStatus
    upload_s: float | None = Field(default=None, description="upload + read-back + compare time")


class MeasurementAssignment(MdsMessage):
    """What the onboard measurement controller needs for one flight (paper 3.5: sent over WiFi to the NUC).

    ``trigger``: ``controller`` — the controller fires the sensors itself when the vehicle is at an
    inspection waypoint, its yaw within ``yaw_tolerance_deg`` and steady (the DJI/NUC path);
    ``autopilot`` — the autopilot's camera items fire them and the controller records the captures
    (the Bebop path).
    """

    SCHEMA = "mds.MeasurementAssignment/7"

    mission_id: str
    vehicle_id: str
    mission: MissionSpec
    flight_plan: FlightPlan
    measurement_plan: MeasurementPlan
    trigger: Literal["controller", "autopilot"] = "controller"
    acceptance_radius_m: float = Field(default=1.0, gt=0)
    yaw_tolerance_deg: float = Field(default=10.0, gt=0, le=180)
    steady_speed_m_s: float = Field(default=0.3, gt=0, description="slower than this counts as steady")


class ParametersRequest(MdsMessage):
    """Ask the drone interface for a vehicle's parameters (queryable ``mds/vehicles/<id>/parameters``);
    ``names`` empty: all of them."""

    SCHEMA = "mds.ParametersRequest/1"

    names: tuple[str, ...] = Field(default=(), description="parameter ids (PX4 names); empty: every one")


class VehicleParameters(MdsMessage):
    """A vehicle's autopilot parameters as read from it over the MAVLink parameter protocol.

    ``values`` by parameter id (PX4 names, integer parameters as whole numbers); ``count`` is how many
    the autopilot says it has (``None`` before it answered), ``complete`` whether all of them were
    received; ``read_unix_ns`` when the read finished (the drone interface's wall clock). Parameters
    the vehicle changes later are kept up to date from its own PARAM_VALUE messages.
    """

    SCHEMA = "mds.VehicleParameters/1"

    vehicle_id: str = Field(min_length=1)
    system_id: int | None = None
    values: dict[str, float] = Field(default_factory=dict)
    types: dict[str, int] = Field(default_factory=dict, description="MAV_PARAM_TYPE of each value")
    count: int | None = Field(default=None, ge=0)
    complete: bool = False
    read_unix_ns: int | None = None
