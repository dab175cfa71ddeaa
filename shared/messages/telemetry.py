"""Vehicle telemetry published by the drone interface (high rate, may be dropped under back-pressure)."""

from __future__ import annotations

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = ["SimTruth", "VehiclePosition"]


class VehiclePosition(MdsMessage):
    """Where a vehicle is, as its autopilot reports it.

    ``seq`` counts the samples of one vehicle's stream from 0, so a reader (the recorder, the
    evaluation) can tell a gap from a pause. ``time_s`` is vehicle time (simulated time for a simulated
    vehicle) since its boot. Velocity is in the local NED frame of the autopilot, metres per second.
    """

    SCHEMA = "mds.VehiclePosition/1"

    vehicle_id: str
    seq: int = Field(ge=0)
    time_s: float = Field(ge=0)
    latitude_deg: float = Field(ge=-90, le=90)
    longitude_deg: float = Field(ge=-180, le=180)
    altitude_amsl_m: float
    altitude_above_home_m: float
    velocity_ned_m_s: tuple[float, float, float]
    heading_deg: float | None = Field(default=None, ge=0, lt=360)


class SimTruth(MdsMessage):
    """The true state of a simulated vehicle, straight from its physics (no sensor noise).

    Published by ``sim_vehicle`` only; a real vehicle has no such stream. It lets tests and the
    evaluation compare what the autopilot reported with where the simulated airframe really was.
    ``time_s`` is simulated time since boot; velocity is local NED (m/s); altitudes in metres.
    """

    SCHEMA = "mds.SimTruth/1"

    vehicle_id: str
    system_id: int = Field(ge=1, le=255)
    seq: int = Field(ge=0)
    time_s: float = Field(ge=0)
    mode: str
    armed: bool
    landed: bool
    latitude_deg: float = Field(ge=-90, le=90)
    longitude_deg: float = Field(ge=-180, le=180)
    altitude_amsl_m: float
    altitude_above_home_m: float
    velocity_ned_m_s: tuple[float, float, float]
    yaw_deg: float
    mission_current_seq: int
    mission_count: int = Field(ge=0)
    mission_finished: bool
    battery_remaining: float = Field(ge=0, le=1, description="fraction of capacity")
    gimbal_pitch_deg: float
    images_captured: int = Field(ge=0)
