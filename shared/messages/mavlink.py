"""MAVLink missions as MDS messages: what the drone interface uploads and the exports write.

Items follow MAVLink's MISSION_ITEM(_INT) fields. Latitude and longitude (``x``/``y``) are degrees here
and become degE7 integers only at the link (:func:`shared.geodesy.deg_to_dege7`); ``z`` is metres in the
item's frame (above home for ``MAV_FRAME_GLOBAL_RELATIVE_ALT``). A parameter MAVLink sends as NaN ("no
change", "use default") is ``None`` here, because NaN does not survive JSON.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = ["MavItem", "MavMission", "canonical_frame"]

_INT_VARIANT = {0: 5, 3: 6, 10: 11}
"""MAV_FRAME_GLOBAL, _RELATIVE_ALT, _TERRAIN_ALT and their ``_INT`` twins: one frame each. With
MISSION_ITEM_INT they mean the same; PX4 stores and reads back the ``_INT`` one (3 comes back as 6)."""


def canonical_frame(frame: int) -> int:
    """The ``_INT`` twin of a global frame (the frame itself otherwise): compare frames through this."""
    return _INT_VARIANT.get(frame, frame)


class MavItem(MdsMessage):
    """One mission item (MISSION_ITEM_INT without the addressing fields)."""

    seq: int = Field(ge=0)
    frame: int = Field(ge=0)
    command: int = Field(ge=0, le=65535)
    current: int = Field(default=0, ge=0, le=1)
    autocontinue: int = Field(default=1, ge=0, le=1)
    param1: float | None = 0.0
    param2: float | None = 0.0
    param3: float | None = 0.0
    param4: float | None = 0.0
    x: float = Field(default=0.0, description="latitude (deg) for positional items, else param5")
    y: float = Field(default=0.0, description="longitude (deg) for positional items, else param6")
    z: float = Field(default=0.0, description="altitude (m, in the item's frame), else param7")
    mission_type: Literal[0, 1, 2] = Field(default=0, description="0 mission, 1 fence, 2 rally")
    waypoint_index: int | None = Field(default=None, description="flight-plan waypoint this item belongs to")


class MavMission(MdsMessage):
    """One uploadable flight: mission items plus geofence and rally points, for one vehicle profile.

    ``home_*`` is the planned home (the take-off point; altitude above mean sea level). A flight plan
    too long for the vehicle's item capacity becomes several missions (``flight_index`` of
    ``flight_count``), each taking off and landing; ``waypoint_first``/``waypoint_last`` give the
    inspection waypoints of the flight plan it covers.
    """

    SCHEMA = "mds.MavMission/1"

    mission_id: str
    vehicle_id: str
    profile: str
    flight_index: int = Field(ge=0)
    flight_count: int = Field(ge=1)
    waypoint_first: int = Field(ge=0)
    waypoint_last: int = Field(ge=0)
    home_latitude_deg: float = Field(ge=-90, le=90)
    home_longitude_deg: float = Field(ge=-180, le=180)
    home_altitude_amsl_m: float
    items: tuple[MavItem, ...] = Field(min_length=2)
    fence: tuple[MavItem, ...] = ()
    rally: tuple[MavItem, ...] = ()
    cruise_speed_m_s: float = Field(gt=0)
