"""Telemetry stream scheduler of the simulated vehicle: PX4's default rates per link, SET_MESSAGE_INTERVAL.

Pure: message ids are MAVLink's, rates in Hz of simulated time (PX4 in lockstep streams in simulated time).
The GCS link (port 14550) uses PX4 SITL's "normal" mode plus the 50 Hz position/attitude streams its
startup script adds; the API link (14540+N) uses the "onboard" mode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["GCS_RATES_HZ", "MSG_ID", "ONBOARD_RATES_HZ", "StreamScheduler"]


class MSG_ID:
    """MAVLink message ids the vehicle streams or answers on request."""

    HEARTBEAT = 0
    SYS_STATUS = 1
    SYSTEM_TIME = 2
    GPS_RAW_INT = 24
    ATTITUDE = 30
    ATTITUDE_QUATERNION = 31
    LOCAL_POSITION_NED = 32
    GLOBAL_POSITION_INT = 33
    MISSION_CURRENT = 42
    MISSION_ITEM_REACHED = 46
    VFR_HUD = 74
    ALTITUDE = 141
    BATTERY_STATUS = 147
    AUTOPILOT_VERSION = 148
    EXTENDED_SYS_STATE = 245
    HOME_POSITION = 242
    CAMERA_INFORMATION = 259
    CAMERA_SETTINGS = 260
    STORAGE_INFORMATION = 261
    CAMERA_CAPTURE_STATUS = 262
    CAMERA_IMAGE_CAPTURED = 263
    PROTOCOL_VERSION = 300
    FLIGHT_INFORMATION = 264
    GIMBAL_DEVICE_ATTITUDE_STATUS = 285


#: PX4 SITL GCS link: mode "normal" and ``mavlink stream -r 50`` for position and attitude.
GCS_RATES_HZ: dict[int, float] = {
    MSG_ID.HEARTBEAT: 1.0,
    MSG_ID.SYS_STATUS: 1.0,
    MSG_ID.EXTENDED_SYS_STATE: 1.0,
    MSG_ID.GPS_RAW_INT: 1.0,
    MSG_ID.GLOBAL_POSITION_INT: 50.0,
    MSG_ID.LOCAL_POSITION_NED: 50.0,
    MSG_ID.ATTITUDE: 50.0,
    MSG_ID.ATTITUDE_QUATERNION: 50.0,
    MSG_ID.VFR_HUD: 4.0,
    MSG_ID.ALTITUDE: 1.0,
    MSG_ID.BATTERY_STATUS: 0.5,
    MSG_ID.HOME_POSITION: 0.5,
    MSG_ID.MISSION_CURRENT: 1.0,
    MSG_ID.MISSION_ITEM_REACHED: 1.0,
}

#: PX4 mode "onboard" (the API link of SITL).
ONBOARD_RATES_HZ: dict[int, float] = {
    MSG_ID.HEARTBEAT: 1.0,
    MSG_ID.SYS_STATUS: 5.0,
    MSG_ID.EXTENDED_SYS_STATE: 5.0,
    MSG_ID.GPS_RAW_INT: 5.0,
    MSG_ID.GLOBAL_POSITION_INT: 50.0,
    MSG_ID.LOCAL_POSITION_NED: 30.0,
    MSG_ID.ATTITUDE: 50.0,
    MSG_ID.ATTITUDE_QUATERNION: 50.0,
    MSG_ID.VFR_HUD: 10.0,
    MSG_ID.ALTITUDE: 10.0,
    MSG_ID.BATTERY_STATUS: 0.5,
    MSG_ID.HOME_POSITION: 0.5,
    MSG_ID.MISSION_CURRENT: 1.0,
    MSG_ID.MISSION_ITEM_REACHED: 1.0,
}

#: Messages SET_MESSAGE_INTERVAL may start although they are not streamed by default.
STREAMABLE: frozenset[int] = frozenset(
    {*GCS_RATES_HZ, MSG_ID.SYSTEM_TIME, MSG_ID.CAMERA_CAPTURE_STATUS, MSG_ID.GIMBAL_DEVICE_ATTITUDE_STATUS}
)


@dataclass(slots=True)
class StreamScheduler:
    """Which messages are due on one link, at intervals of simulated time.

    Parameters
    ----------
    defaults_hz
        Message id -> default rate in Hz (the mode's table).
    """

    defaults_hz: dict[int, float]
    intervals_s: dict[int, float] = field(default_factory=dict)
    _next_s: dict[int, float] = field(default_factory=dict)
    _once: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.intervals_s = {mid: 1.0 / hz for mid, hz in self.defaults_hz.items() if hz > 0}

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """Apply SET_MESSAGE_INTERVAL: -1 stops, 0 restores the default, > 0 sets the interval.

        Returns False for a message this vehicle cannot stream (the command is then DENIED).
        """
        if msg_id not in STREAMABLE:
            return False
        if interval_us < 0:
            self.intervals_s.pop(msg_id, None)
            self._next_s.pop(msg_id, None)
        elif interval_us == 0:
            hz = self.defaults_hz.get(msg_id, 0.0)
            if hz > 0:
                self.intervals_s[msg_id] = 1.0 / hz
            else:
                self.intervals_s.pop(msg_id, None)
        else:
            self.intervals_s[msg_id] = max(interval_us * 1e-6, 1e-3)
        self._next_s.pop(msg_id, None)
        return True

    def interval_us(self, msg_id: int) -> int:
        """The current interval (MESSAGE_INTERVAL reply): -1 if not streamed."""
        interval = self.intervals_s.get(msg_id)
        return -1 if interval is None else round(interval * 1e6)

    def request_once(self, msg_id: int) -> None:
        """Queue one emission (REQUEST_MESSAGE)."""
        self._once.append(msg_id)

    def due(self, now_s: float) -> list[int]:
        """The message ids to send now, each at most once, advancing their schedules."""
        out: list[int] = []
        for mid, interval in self.intervals_s.items():
            nxt = self._next_s.get(mid)
            if nxt is None or now_s + 1e-9 >= nxt:
                out.append(mid)
                # keep the phase; if late by more than an interval, restart from now
                base = now_s if nxt is None or now_s - nxt > interval else nxt
                self._next_s[mid] = base + interval
        for mid in self._once:
            if mid not in out:
                out.append(mid)
        self._once.clear()
        return out
