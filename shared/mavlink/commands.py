"""MAVLink's MAV_CMD values by name (``MavCmd.NAV_WAYPOINT == 16``), taken from pymavlink's MAVLink 2
common dialect: the one place the project's command numbers come from, for the ground side's translation
and the simulated vehicle alike. The type checker reads ``commands.pyi`` instead, which names the members
the project uses."""

from __future__ import annotations

from enum import IntEnum

from pymavlink.dialects.v20 import common as _common

__all__ = ["MavCmd"]

_PREFIX = "MAV_CMD_"

MavCmd = IntEnum(
    "MavCmd",
    {name[len(_PREFIX):]: value for name, value in vars(_common).items()
     if name.startswith(_PREFIX) and isinstance(value, int) and name != "MAV_CMD_ENUM_END"},
)
"""Every MAV_CMD of the common dialect, named without its ``MAV_CMD_`` prefix."""
