"""Mission items as the simulated vehicle stores them, and PX4 v1.16's per-item acceptance rules.

Pure: no pymavlink. The numeric constants are MAVLink's (``MAV_CMD``, ``MAV_FRAME``,
``MAV_MISSION_RESULT``), repeated here so the navigator does not depend on a MAVLink library.

Each acceptance rule is a named predicate returning a stable ``MAV_MISSION_RESULT`` code, as in PX4's
``MavlinkMissionManager::parse_mavlink_mission_item``: an item is refused at upload with
``MAV_MISSION_UNSUPPORTED_FRAME`` if its frame is not one PX4 stores, ``MAV_MISSION_UNSUPPORTED`` if
its command is not one PX4 executes in that frame (CONDITION_YAW is refused; DO and camera items only
in ``MAV_FRAME_MISSION``), and ``MAV_MISSION_INVALID_PARAMn`` for a value out of its domain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.mavlink.commands import MavCmd

__all__ = [
    "FENCE_COMMANDS",
    "FRAME",
    "GLOBAL_FRAMES",
    "MISSION_DO_COMMANDS",
    "MISSION_POSITION_COMMANDS",
    "MISSION_RESULT",
    "MISSION_TYPE",
    "MissionItem",
    "check_item",
]


class FRAME:
    """``MAV_FRAME`` values."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


class MISSION_RESULT:
    """``MAV_MISSION_RESULT`` values."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class MISSION_TYPE:
    """``MAV_MISSION_TYPE`` values."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


GLOBAL_FRAMES = frozenset(
    {
        FRAME.GLOBAL,
        FRAME.GLOBAL_RELATIVE_ALT,
        FRAME.GLOBAL_INT,
        FRAME.GLOBAL_RELATIVE_ALT_INT,
        FRAME.GLOBAL_TERRAIN_ALT,
        FRAME.GLOBAL_TERRAIN_ALT_INT,
    }
)

#: Commands PX4 accepts in a mission with a global frame (they carry a position).
MISSION_POSITION_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.DO_SET_ROI_LOCATION,
    }
)

#: Commands PX4 accepts in a mission only with ``MAV_FRAME_MISSION``; the subset the vehicle executes.
MISSION_DO_COMMANDS = frozenset(
    {
        MavCmd.NAV_RETURN_TO_LAUNCH,
        MavCmd.NAV_DELAY,
        MavCmd.DO_JUMP,
        MavCmd.DO_CHANGE_SPEED,
        MavCmd.DO_SET_ROI_NONE,
        MavCmd.DO_DIGICAM_CONTROL,
        MavCmd.DO_MOUNT_CONFIGURE,
        MavCmd.DO_MOUNT_CONTROL,
        MavCmd.DO_SET_CAM_TRIGG_DIST,
        MavCmd.DO_SET_CAM_TRIGG_INTERVAL,
        MavCmd.DO_GIMBAL_MANAGER_PITCHYAW,
        MavCmd.DO_GIMBAL_MANAGER_CONFIGURE,
        MavCmd.IMAGE_START_CAPTURE,
        MavCmd.IMAGE_STOP_CAPTURE,
        MavCmd.VIDEO_START_CAPTURE,
        MavCmd.VIDEO_STOP_CAPTURE,
        MavCmd.SET_CAMERA_MODE,
        MavCmd.SET_CAMERA_ZOOM,
        MavCmd.SET_CAMERA_FOCUS,
    }
)

FENCE_COMMANDS = frozenset(
    {
        MavCmd.NAV_FENCE_RETURN_POINT,
        MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
        MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
    }
)


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One stored item, field for field as ``MISSION_ITEM_INT`` (x, y in degE7 for global frames; z in m)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION_TYPE.MISSION

    @property
    def latitude_deg(self) -> float:
        return self.x * 1e-7

    @property
    def longitude_deg(self) -> float:
        return self.y * 1e-7

    @property
    def is_position_item(self) -> bool:
        return self.frame in GLOBAL_FRAMES and self.command in MISSION_POSITION_COMMANDS


def _frame_supported(item: MissionItem) -> bool:
    return item.frame in GLOBAL_FRAMES or item.frame == FRAME.MISSION


def _command_supported(item: MissionItem) -> bool:
    if item.mission_type == MISSION_TYPE.FENCE:
        return item.command in FENCE_COMMANDS and item.frame in GLOBAL_FRAMES
    if item.mission_type == MISSION_TYPE.RALLY:
        return item.command == MavCmd.NAV_RALLY_POINT and item.frame in GLOBAL_FRAMES
    if item.frame in GLOBAL_FRAMES:
        return item.command in MISSION_POSITION_COMMANDS
    return item.command in MISSION_DO_COMMANDS


def _latitude_valid(item: MissionItem) -> bool:
    return item.frame not in GLOBAL_FRAMES or -900_000_000 <= item.x <= 900_000_000


def _longitude_valid(item: MissionItem) -> bool:
    return item.frame not in GLOBAL_FRAMES or -1_800_000_000 <= item.y <= 1_800_000_000


def _altitude_valid(item: MissionItem) -> bool:
    return item.frame not in GLOBAL_FRAMES or math.isfinite(item.z)


def _param1_valid(item: MissionItem) -> bool:
    if item.command in (MavCmd.NAV_LOITER_TIME, MavCmd.NAV_DELAY, MavCmd.NAV_WAYPOINT):
        return (
            (math.isfinite(item.param1)
            and item.param1 >= 0.0)
            or (item.command == MavCmd.NAV_DELAY and item.param1 == -1.0)
        )
    if item.command == MavCmd.DO_JUMP:
        return math.isfinite(item.param1) and item.param1 >= 0.0
    return True


def _param2_valid(item: MissionItem) -> bool:
    if item.command == MavCmd.NAV_WAYPOINT:
        return not math.isfinite(item.param2) or item.param2 >= 0.0  # acceptance radius
    if item.command == MavCmd.DO_JUMP:
        return math.isfinite(item.param2)
    if item.command == MavCmd.IMAGE_START_CAPTURE:
        return math.isfinite(item.param2) and item.param2 >= 0.0  # interval, s
    return True


def _param3_valid(item: MissionItem) -> bool:
    if item.command == MavCmd.IMAGE_START_CAPTURE:
        return math.isfinite(item.param3) and item.param3 >= 0.0  # total images
    return True


def check_item(item: MissionItem) -> int:
    """The ``MAV_MISSION_RESULT`` PX4 answers for an uploaded item (``ACCEPTED`` if it is stored)."""
    if not _frame_supported(item):
        return MISSION_RESULT.UNSUPPORTED_FRAME
    if not _command_supported(item):
        return MISSION_RESULT.UNSUPPORTED
    if not _latitude_valid(item):
        return MISSION_RESULT.INVALID_PARAM5_X
    if not _longitude_valid(item):
        return MISSION_RESULT.INVALID_PARAM6_Y
    if not _altitude_valid(item):
        return MISSION_RESULT.INVALID_PARAM7
    if not _param1_valid(item):
        return MISSION_RESULT.INVALID_PARAM1
    if not _param2_valid(item):
        return MISSION_RESULT.INVALID_PARAM2
    if not _param3_valid(item):
        return MISSION_RESULT.INVALID_PARAM3
    return MISSION_RESULT.ACCEPTED
