"""COMMAND_LONG / COMMAND_INT handling of the simulated vehicle: each command to a ``MAV_RESULT`` (PX4 v1.16).

Pure: the handler acts on the navigator, the camera and the stream schedulers, and returns a
:class:`CommandOutcome` with the result and the messages the vehicle must send in reply
(``MessageRequest``: which component sends which message id). Unknown commands are
``MAV_RESULT_UNSUPPORTED``; commands in the wrong state are ``DENIED`` or ``TEMPORARILY_REJECTED``;
nothing here raises on bad parameters.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from services.sim_vehicle.navigator import ACK, FlightMode, Navigator, camera_id
from services.sim_vehicle.telemetry import MSG_ID, StreamScheduler
from shared.mavlink.camera import VIDEO_COMMANDS, Camera, capture_command
from shared.mavlink.commands import MavCmd

__all__ = [
    "AUTOPILOT_COMPONENT_ID",
    "CAMERA_COMPONENT_ID",
    "CommandHandler",
    "CommandOutcome",
    "MessageRequest",
]

AUTOPILOT_COMPONENT_ID = 1
CAMERA_COMPONENT_ID = 100
FORCE_MAGIC = 21196.0  # param2 of COMPONENT_ARM_DISARM that forces the action
GET_MESSAGE_INTERVAL = 510
REQUEST_PROTOCOL_VERSION = 519
DO_SET_MISSION_CURRENT = 224

_CAMERA_COMMANDS = frozenset(
    {
        MavCmd.IMAGE_START_CAPTURE,
        MavCmd.IMAGE_STOP_CAPTURE,
        MavCmd.VIDEO_START_CAPTURE,
        MavCmd.VIDEO_STOP_CAPTURE,
        MavCmd.REQUEST_CAMERA_INFORMATION,
        MavCmd.REQUEST_CAMERA_SETTINGS,
        MavCmd.REQUEST_STORAGE_INFORMATION,
        MavCmd.REQUEST_CAMERA_CAPTURE_STATUS,
        MavCmd.SET_CAMERA_MODE,
        MavCmd.SET_CAMERA_ZOOM,
        MavCmd.SET_CAMERA_FOCUS,
        MavCmd.DO_DIGICAM_CONTROL,
        MavCmd.DO_SET_CAM_TRIGG_DIST,
        MavCmd.DO_SET_CAM_TRIGG_INTERVAL,
    }
)


@dataclass(frozen=True, slots=True)
class MessageRequest:
    """A reply message to send: from ``component_id``, message ``msg_id``, with ``argument`` if it needs
    one."""

    component_id: int
    msg_id: int
    argument: float = 0.0


@dataclass(frozen=True, slots=True)
class CommandOutcome:
    """``MAV_RESULT`` and follow-up messages of one command (``None`` result: no ack, not for us)."""

    result: int | None
    replies: tuple[MessageRequest, ...] = field(default_factory=tuple)


def _finite(x: float) -> bool:
    return isinstance(x, float | int) and math.isfinite(x)


class CommandHandler:
    """Dispatch of ``MAV_CMD`` to the vehicle's parts.

    Parameters
    ----------
    navigator, camera
        The parts commands act on.
    streams
        Returns the stream scheduler of the link the command came on (SET_MESSAGE_INTERVAL is per link,
        as in PX4).
    now_s
        Simulated time, for camera timing.
    """

    def __init__(self, navigator: Navigator, camera: Camera, now_s: Callable[[], float]) -> None:
        self.nav = navigator
        self.camera = camera
        self._now_s = now_s

    def handle(
        self,
        target_component: int,
        command: int,
        params: tuple[float, float, float, float, float, float, float],
        streams: StreamScheduler,
    ) -> CommandOutcome:
        """Execute one command addressed to ``target_component`` (0 = broadcast)."""
        if target_component == CAMERA_COMPONENT_ID or (
            command in _CAMERA_COMMANDS and target_component in (0, AUTOPILOT_COMPONENT_ID)
        ):
            outcome = self._camera(command, params, streams)
            if outcome is not None:
                return outcome
            if target_component == CAMERA_COMPONENT_ID:
                return CommandOutcome(ACK.UNSUPPORTED)
        if target_component not in (0, AUTOPILOT_COMPONENT_ID):
            return CommandOutcome(None)
        return self._autopilot(command, params, streams)

    # ------------------------------------------------------------------ autopilot
    def _autopilot(
        self,
        command: int,
        p: tuple[float, float, float, float, float, float, float],
        streams: StreamScheduler,
    ) -> CommandOutcome:
        nav = self.nav
        me = AUTOPILOT_COMPONENT_ID
        if command == MavCmd.COMPONENT_ARM_DISARM:
            force = p[1] == FORCE_MAGIC
            if p[0] == 1.0:
                return CommandOutcome(nav.arm(force))
            if p[0] == 0.0:
                return CommandOutcome(nav.disarm(force))
            return CommandOutcome(ACK.DENIED)
        if command == MavCmd.NAV_TAKEOFF:
            return CommandOutcome(nav.takeoff(p[6] if _finite(p[6]) else None))
        if command == MavCmd.NAV_LAND:
            return CommandOutcome(nav.land())
        if command == MavCmd.NAV_RETURN_TO_LAUNCH:
            return CommandOutcome(nav.return_to_launch())
        if command == MavCmd.MISSION_START:
            first = int(p[0]) if _finite(p[0]) else 0
            return CommandOutcome(nav.mission_start(first, None))
        if command == MavCmd.DO_SET_MODE:
            if not (_finite(p[0]) and int(p[0]) & 1):  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                return CommandOutcome(ACK.UNSUPPORTED)
            mode = FlightMode.from_main_sub(
                int(p[1]) if _finite(p[1]) else -1, int(p[2]) if _finite(p[2]) else 0
            )
            if mode is None:
                return CommandOutcome(ACK.UNSUPPORTED)
            return CommandOutcome(nav.set_mode(mode))
        if command == MavCmd.DO_PAUSE_CONTINUE:
            if p[0] == 0.0:
                return CommandOutcome(nav.set_mode(FlightMode.HOLD))
            return CommandOutcome(nav.set_mode(FlightMode.MISSION))
        if command == DO_SET_MISSION_CURRENT:
            ok = _finite(p[0]) and nav.set_current(int(p[0]))
            return CommandOutcome(
                ACK.ACCEPTED if ok else ACK.DENIED, (MessageRequest(me, MSG_ID.MISSION_CURRENT),)
            )
        if command == MavCmd.DO_CHANGE_SPEED:
            return CommandOutcome(nav.change_speed(p[1]))
        if command == MavCmd.CONDITION_YAW:
            return CommandOutcome(nav.condition_yaw(p[0], p[2], bool(p[3])))
        if command == MavCmd.DO_MOUNT_CONTROL:
            return CommandOutcome(nav.gimbal(p[0], p[2]))
        if command == MavCmd.DO_GIMBAL_MANAGER_PITCHYAW:
            return CommandOutcome(nav.gimbal(p[0], p[1]))
        if command in (MavCmd.DO_GIMBAL_MANAGER_CONFIGURE, MavCmd.DO_MOUNT_CONFIGURE):
            return CommandOutcome(ACK.ACCEPTED)
        if command == MavCmd.SET_MESSAGE_INTERVAL:
            if not _finite(p[0]) or not _finite(p[1]):
                return CommandOutcome(ACK.DENIED)
            ok = streams.set_interval(int(p[0]), p[1])
            return CommandOutcome(ACK.ACCEPTED if ok else ACK.DENIED)
        if command == GET_MESSAGE_INTERVAL:
            if not _finite(p[0]):
                return CommandOutcome(ACK.DENIED)
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, -1, p[0]),))
        if command == MavCmd.REQUEST_MESSAGE:
            if not _finite(p[0]):
                return CommandOutcome(ACK.DENIED)
            msg_id = int(p[0])
            if msg_id not in _REQUESTABLE:
                return CommandOutcome(ACK.DENIED)
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, msg_id),))
        if command == MavCmd.REQUEST_AUTOPILOT_CAPABILITIES:
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, MSG_ID.AUTOPILOT_VERSION),))
        if command == REQUEST_PROTOCOL_VERSION:
            return CommandOutcome(ACK.UNSUPPORTED)  # PROTOCOL_VERSION is not in the common dialect we build
        if command == MavCmd.GET_HOME_POSITION:
            if not nav.home_set:
                return CommandOutcome(ACK.TEMPORARILY_REJECTED)
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, MSG_ID.HOME_POSITION),))
        if command == MavCmd.PREFLIGHT_REBOOT_SHUTDOWN:
            return CommandOutcome(ACK.DENIED if nav.armed else ACK.UNSUPPORTED)
        return CommandOutcome(ACK.UNSUPPORTED)

    # ------------------------------------------------------------------ camera
    def _camera(
        self,
        command: int,
        p: tuple[float, float, float, float, float, float, float],
        streams: StreamScheduler,
    ) -> CommandOutcome | None:
        cam = self.camera
        me = CAMERA_COMPONENT_ID
        now = self._now_s()
        done = capture_command(cam, command, p, now, camera_id(p[0]))
        if done is not None:
            status = (MessageRequest(me, MSG_ID.CAMERA_CAPTURE_STATUS),) if command in VIDEO_COMMANDS else ()
            return CommandOutcome(ACK.ACCEPTED if done else ACK.DENIED, status)
        if command == MavCmd.DO_SET_CAM_TRIGG_DIST:
            if not _finite(p[0]) or p[0] < 0:
                return CommandOutcome(ACK.DENIED)
            cam.set_trigger_distance(p[0])
            return CommandOutcome(ACK.ACCEPTED)
        if command == MavCmd.DO_SET_CAM_TRIGG_INTERVAL:
            if not _finite(p[0]) or p[0] < 0:
                return CommandOutcome(ACK.DENIED)
            if p[0] == 0:
                cam.stop_images()
            else:
                cam.start_images(now, p[0] / 1000.0, 0)
            return CommandOutcome(ACK.ACCEPTED)
        if command == MavCmd.REQUEST_CAMERA_INFORMATION:
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, MSG_ID.CAMERA_INFORMATION),))
        if command == MavCmd.REQUEST_CAMERA_SETTINGS:
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, MSG_ID.CAMERA_SETTINGS),))
        if command == MavCmd.REQUEST_STORAGE_INFORMATION:
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, MSG_ID.STORAGE_INFORMATION),))
        if command == MavCmd.REQUEST_CAMERA_CAPTURE_STATUS:
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, MSG_ID.CAMERA_CAPTURE_STATUS),))
        if command in (MavCmd.SET_CAMERA_MODE, MavCmd.SET_CAMERA_ZOOM, MavCmd.SET_CAMERA_FOCUS):
            return CommandOutcome(ACK.ACCEPTED)
        if command == MavCmd.REQUEST_MESSAGE and _finite(p[0]) and int(p[0]) == MSG_ID.CAMERA_IMAGE_CAPTURED:
            # a ground station re-requests captures it missed: param2 first index, param3 range
            captures = cam.recall(p[1], p[2])
            if captures is None:
                return CommandOutcome(ACK.DENIED)
            return CommandOutcome(
                ACK.ACCEPTED,
                tuple(MessageRequest(me, MSG_ID.CAMERA_IMAGE_CAPTURED, c.image_index) for c in captures),
            )
        if command == MavCmd.REQUEST_MESSAGE and _finite(p[0]) and int(p[0]) in _CAMERA_REQUESTABLE:
            return CommandOutcome(ACK.ACCEPTED, (MessageRequest(me, int(p[0])),))
        return None


_REQUESTABLE = frozenset(
    {
        MSG_ID.AUTOPILOT_VERSION,
        MSG_ID.HOME_POSITION,
        MSG_ID.MISSION_CURRENT,
        MSG_ID.GLOBAL_POSITION_INT,
        MSG_ID.LOCAL_POSITION_NED,
        MSG_ID.ATTITUDE,
        MSG_ID.ATTITUDE_QUATERNION,
        MSG_ID.GPS_RAW_INT,
        MSG_ID.SYS_STATUS,
        MSG_ID.BATTERY_STATUS,
        MSG_ID.EXTENDED_SYS_STATE,
        MSG_ID.VFR_HUD,
        MSG_ID.ALTITUDE,
        MSG_ID.HEARTBEAT,
        MSG_ID.SYSTEM_TIME,
    }
)

_CAMERA_REQUESTABLE = frozenset(
    {
        MSG_ID.CAMERA_INFORMATION,
        MSG_ID.CAMERA_SETTINGS,
        MSG_ID.STORAGE_INFORMATION,
        MSG_ID.CAMERA_CAPTURE_STATUS,
    }
)
