"""PX4 conventions the ground side needs: custom modes, result names (no I/O, no pymavlink)."""

from __future__ import annotations

__all__ = ["MAV_MISSION_RESULT", "MAV_RESULT", "PX4_MODES", "mode_name", "px4_custom_mode"]

PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (1, 0),
    "ALTCTL": (2, 0),
    "POSCTL": (3, 0),
    "READY": (4, 1),
    "TAKEOFF": (4, 2),
    "HOLD": (4, 3),
    "MISSION": (4, 4),
    "RTL": (4, 5),
    "LAND": (4, 6),
    "STABILIZED": (7, 0),
}
"""PX4 flight modes as (main mode, sub mode) of HEARTBEAT.custom_mode (px4_custom_mode.h)."""

MAV_RESULT = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
              5: "IN_PROGRESS", 6: "CANCELLED"}

MAV_MISSION_RESULT = {
    0: "ACCEPTED", 1: "ERROR", 2: "UNSUPPORTED_FRAME", 3: "UNSUPPORTED", 4: "NO_SPACE", 5: "INVALID",
    6: "INVALID_PARAM1", 7: "INVALID_PARAM2", 8: "INVALID_PARAM3", 9: "INVALID_PARAM4",
    10: "INVALID_PARAM5_X", 11: "INVALID_PARAM6_Y", 12: "INVALID_PARAM7", 13: "INVALID_SEQUENCE",
    14: "DENIED", 15: "OPERATION_CANCELLED",
}


def px4_custom_mode(name: str) -> int:
    """HEARTBEAT/DO_SET_MODE custom mode of a PX4 mode name (main mode byte 2, sub mode byte 3)."""
    main, sub = PX4_MODES[name]
    return (main << 16) | (sub << 24)


def mode_name(custom_mode: int) -> str:
    """The PX4 mode name of a custom mode, or ``UNKNOWN(main.sub)``."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    for name, (m, s) in PX4_MODES.items():
        if m == main and (s == sub or main != 4):
            return name
    return f"UNKNOWN({main}.{sub})"
