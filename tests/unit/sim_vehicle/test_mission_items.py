"""Per-item acceptance as PX4 v1.16 answers it (MAV_MISSION_RESULT codes)."""

from __future__ import annotations

import pytest

from services.sim_vehicle.mission_items import (
    FRAME,
    MISSION_RESULT,
    MISSION_TYPE,
    MissionItem,
    check_item,
)
from shared.mavlink.commands import MavCmd

LAT, LON = 473977420, 85455940


def _item(command: int, frame: int = FRAME.GLOBAL_RELATIVE_ALT_INT, **kw: object) -> MissionItem:
    fields: dict[str, object] = {"seq": 0, "frame": frame, "command": command, "x": LAT, "y": LON, "z": 10.0}
    fields.update(kw)
    return MissionItem(**fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("item", "code"),
    [
        (_item(MavCmd.NAV_WAYPOINT), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.NAV_TAKEOFF), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.NAV_LAND), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.CONDITION_YAW, FRAME.MISSION), MISSION_RESULT.UNSUPPORTED),
        (_item(MavCmd.CONDITION_YAW), MISSION_RESULT.UNSUPPORTED),
        (_item(MavCmd.IMAGE_START_CAPTURE, FRAME.MISSION, param2=2.0), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.IMAGE_START_CAPTURE, param2=2.0), MISSION_RESULT.UNSUPPORTED),  # DO items need frame 2
        (_item(MavCmd.DO_MOUNT_CONTROL, FRAME.MISSION), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.DO_GIMBAL_MANAGER_PITCHYAW, FRAME.MISSION), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.NAV_DELAY, FRAME.MISSION, param1=3.0), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.DO_CHANGE_SPEED, FRAME.MISSION, param2=3.0), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.VIDEO_START_CAPTURE, FRAME.MISSION), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.NAV_WAYPOINT, FRAME.LOCAL_NED), MISSION_RESULT.UNSUPPORTED_FRAME),
        (_item(MavCmd.NAV_WAYPOINT, 77), MISSION_RESULT.UNSUPPORTED_FRAME),
        (_item(9999), MISSION_RESULT.UNSUPPORTED),
        (_item(MavCmd.NAV_WAYPOINT, x=900_000_001), MISSION_RESULT.INVALID_PARAM5_X),
        (_item(MavCmd.NAV_WAYPOINT, x=900_000_000), MISSION_RESULT.ACCEPTED),
        (_item(MavCmd.NAV_WAYPOINT, y=-1_800_000_001), MISSION_RESULT.INVALID_PARAM6_Y),
        (_item(MavCmd.NAV_WAYPOINT, z=float("nan")), MISSION_RESULT.INVALID_PARAM7),
        (_item(MavCmd.NAV_LOITER_TIME, param1=-1.0), MISSION_RESULT.INVALID_PARAM1),
        (_item(MavCmd.NAV_LOITER_TIME, param1=0.0), MISSION_RESULT.ACCEPTED),
        # not in a mission
        (_item(MavCmd.NAV_FENCE_CIRCLE_INCLUSION, param1=50.0), MISSION_RESULT.UNSUPPORTED),
        (
            _item(MavCmd.NAV_FENCE_CIRCLE_INCLUSION, param1=50.0, mission_type=MISSION_TYPE.FENCE),
            MISSION_RESULT.ACCEPTED,
        ),
        (_item(MavCmd.NAV_WAYPOINT, mission_type=MISSION_TYPE.FENCE), MISSION_RESULT.UNSUPPORTED),
        (_item(MavCmd.NAV_RALLY_POINT, mission_type=MISSION_TYPE.RALLY), MISSION_RESULT.ACCEPTED),
    ],
)
def test_check_item(item: MissionItem, code: int) -> None:
    assert check_item(item) == code
